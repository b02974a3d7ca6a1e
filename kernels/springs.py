"""Spring (strut) creation: every pair of temporary positions within the threshold D whose segment stays inside
the envelope (:func:`struts.strut_inside`)."""

import warp as wp

from .struts import strut_inside


@wp.kernel
def build_springs(
    grid: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    l0: float,
    threshold: float,
    edges: wp.array(dtype=wp.vec2i),
    edge_count: wp.array(dtype=wp.int32),
    valence: wp.array(dtype=wp.int32),
    mesh: wp.uint64,
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
    strut_tolerance: float,
    concave_max: float,
    max_dist: float,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
):
    """One thread per node: count neighbours within ``threshold`` (their segment inside the envelope, see
    ``struts.strut_inside``) and write pairs i < j; a pair whose segment leaves the envelope and is nearer than
    ``l0`` is written as the contact (i, -1 - j) (it repels, see ``forces.contact_force``, but is no strut).

    ``edge_count[0]`` is advanced atomically for every pair, also past ``edges.shape[0]``,
    so the host can see an overflow, grow the buffer and launch again.
    """
    i = wp.tid()
    p = t[i]
    r2 = threshold * threshold
    deg = int(0)
    query = wp.hash_grid_query(grid, p, threshold)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            d = t[j] - p
            dd = wp.dot(d, d)
            if dd <= r2:
                inside = strut_inside(mesh, t, reach, concave_reach, speed, i, j, strut_tolerance, concave_max,
                                      max_dist, feature_eps, winding_accuracy, sign_mode)
                if inside:
                    deg += 1
                if i < j and (inside or dd < l0 * l0):
                    slot = wp.atomic_add(edge_count, 0, 1)
                    if slot < edges.shape[0]:
                        edges[slot] = wp.vec2i(i, wp.where(inside, j, -1 - j))
    valence[i] = deg


@wp.func
def collect_candidates(
    query: wp.HashGridQuery,
    t: wp.array(dtype=wp.vec3),
    i: int,
    radius: float,
    candidates: wp.array2d(dtype=wp.int32),
):
    """Every j != i of ``query`` within ``radius`` of t[i] into column i of ``candidates`` (as far as its S rows
    go); returns the true count, also past S."""
    p = t[i]
    r2 = radius * radius
    slots = candidates.shape[0]
    c = int(0)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            d = t[j] - p
            if wp.dot(d, d) <= r2:
                if c < slots:
                    candidates[c, i] = j
                c += 1
    return c


@wp.kernel
def build_candidates(
    grid: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    radius: float,
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    overflow: wp.array(dtype=wp.int32),
):
    """Verlet candidate list: every j != i within ``radius`` (the threshold D plus a skin).

    ``candidates`` is (S, N): candidate c of node i at ``candidates[c, i]`` (the threads of a warp
    read neighbouring addresses; a 2-d array's offsets are 64-bit, so S x N may pass 2^31).
    ``candidate_count[i]`` is the true count, also past S; the largest count above S goes to
    ``overflow[0]`` so the host can grow the list and build again: candidates are never dropped.
    """
    i = wp.tid()
    c = collect_candidates(wp.hash_grid_query(grid, t[i], radius), t, i, radius, candidates)
    candidate_count[i] = c
    if c > candidates.shape[0]:
        wp.atomic_max(overflow, 0, c)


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
    """Node i's springs (i < j within ``threshold``, not ``cut``) among its candidates, into the spring buffer.

    ``edge_count[0]`` advances for every spring, also past the buffer's capacity (see ``build_springs``).
    """
    p = t[i]
    r2 = threshold * threshold
    for c in range(candidate_count[i]):
        j = candidates[c, i]
        if i < j:
            d = t[j] - p
            if wp.dot(d, d) <= r2 and (use_cut == 0 or cut[c, i] == wp.int8(0)):
                slot = wp.atomic_add(edge_count, 0, 1)
                if slot < edges.shape[0]:
                    edges[slot] = wp.vec2i(i, j)


@wp.kernel
def springs_from_candidates(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    threshold: float,
    edges: wp.array(dtype=wp.vec2i),
    edge_count: wp.array(dtype=wp.int32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """The springs (i < j within ``threshold``, not ``cut``) among the candidates, into the spring buffer (counting
    past it)."""
    write_candidate_springs(t, candidates, candidate_count, wp.tid(), threshold, edges, edge_count, use_cut, cut)
