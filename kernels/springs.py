"""Spring (strut) creation: every pair of temporary positions within the threshold D whose segment stays inside
the envelope (:func:`struts.strut_inside`)."""

import warp as wp

from .grid import collect_in_cells
from .rows import CUT_ALL, WF_THRESHOLD, world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.func
def candidate_spring(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    c: int,
    i: int,
    p: wp.vec3,
    r2: float,
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """The node j of node i's candidate c where (i, j) is a spring of i's (i < j, within sqrt(r2) at the temporary
    positions t, p = t[i], and not all ``cut``); -1 where it is not."""
    j = candidates[c, i]
    if i < j:
        d = t[j] - p
        if wp.dot(d, d) <= r2 and (use_cut == 0 or cut[c, i] != CUT_ALL):
            return j
    return -1


@wp.func
def write_candidate_springs(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    i: int,
    threshold: float,
    edges: wp.array(dtype=wp.vec2i),
    edge_count: wp.array(dtype=wp.int32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """Node i's springs (i < j within ``threshold``, not all ``cut``) among its candidates, into the spring buffer.

    ``edge_count[0]`` advances for every spring, also past the buffer's capacity, so the host can
    see an overflow, grow the buffer and launch again.
    """
    p = t[i]
    r2 = threshold * threshold
    for c in range(candidate_count[i]):
        j = candidate_spring(t, candidates, c, i, p, r2, use_cut, cut)
        if j >= 0:
            slot = wp.atomic_add(edge_count, 0, 1)
            if slot < edges.shape[0]:
                edges[slot] = wp.vec2i(i, j)


@wp.kernel
def build_candidates(
    geom: wp.array2d(dtype=wp.float32),
    dims: wp.array2d(dtype=wp.int32),
    cell_start: wp.array(dtype=wp.int32),
    cell_end: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    t: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    rebuild: wp.array(dtype=wp.int32),
    t_build: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=wp.float32),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    overflow: wp.array(dtype=wp.int32),
):
    """Verlet candidates of each node among its own world's nodes within that world's ``radius``, from the cell grid
    (``kernels/grid.py``: its cells, their ranges of the sorted slots), for the worlds with ``rebuild[w]`` set (the
    others keep their lists); t_build = t for the nodes rebuilt.

    Candidate c of slot i at [c, i]; the true count is kept past the list's S slots, and the longest list's count
    into ``overflow`` where it outgrows them.
    """
    i = wp.tid()
    w = world_of(start, i)
    if rebuild[w] == 0:
        return
    t_build[i] = t[i]
    c = collect_in_cells(t, i, w, radius[w], geom, dims, cell_start, cell_end, order, candidates)
    candidate_count[i] = c
    if c > candidates.shape[0]:
        wp.atomic_max(overflow, 0, c)


@wp.kernel
def springs_from_candidates(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    edges: wp.array(dtype=wp.vec2i),
    edge_count: wp.array(dtype=wp.int32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """The springs (slot i < j within the world's D, not ``cut``) among the candidates of active worlds into the
    spring buffer.

    ``edge_count[0]`` advances for every spring, also past the buffer's capacity.
    """
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    write_candidate_springs(t, candidates, candidate_count, i, wf[w, WF_THRESHOLD], edges, edge_count, use_cut, cut)
