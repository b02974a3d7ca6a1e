"""Many independent lattices ("worlds") in one launch.

Every node slot belongs to one world (``world``: (N,) int32, constant: the slots of world w are the
contiguous range ``start[w] .. start[w + 1]``). Per-world numbers live in small arrays indexed by
the world: ``wf`` (B, WF_COLUMNS) float32 with l0, the threshold D, k, k_a, the pad height and the
damping of the iteration; ``active`` (B,) int32 (0: the world is finished and its nodes stay put).
Worlds never interact: the hash grid is grouped by world and every query names its world.

The force law, the boundary response and the integration are the single-world functions of
``forces``, ``boundary`` and ``integrate``; with the fixed-point force sums a world's lattice is
bit-identical to the same lattice run alone.
"""

import warp as wp

from .boundary import boundary_response
from .forces import candidate_forces, from_fixed
from .reduce import fold_valence, order_bits
from .reorder import cell_index
from .springs import collect_candidates, write_candidate_springs
from .struts import flag_pairs, reach_of

WF_L0 = wp.constant(0)
WF_THRESHOLD = wp.constant(1)
WF_K = wp.constant(2)
WF_KA = wp.constant(3)
WF_PAD = wp.constant(4)
WF_DAMPING = wp.constant(5)
WF_STRUT = wp.constant(6)
"""The strut test's tolerance, scene units (< 0: a convex envelope, no test; see ``struts.strut_inside``)."""
WF_INSET = wp.constant(7)
"""How far the envelope is contracted (compression mode "contract"; 0: the pad's response)."""
WF_COLUMNS = 8

WS_MIN, WS_MAX, WS_DEGREE_SUM, WS_BELOW, WS_ABOVE = 0, 1, 2, 3, 4
WS_COLUMNS = 5

WM_SPEED = wp.constant(0)
"""Columns of the per-world motion array (B, 2): the largest |v| of the move, the largest drift since the list build."""
WM_DRIFT = wp.constant(1)
WM_COLUMNS = 2


@wp.kernel
def predict_worlds(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    t_build: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    slots: int,
    partial: wp.array2d(dtype=wp.int32),
):
    """t = x + v for the nodes of active worlds; the largest |t - t_build| of world w's nodes into its partial
    slots ``partial[w * slots + i % slots, WM_DRIFT]`` as float32 bits (folded by ``fold_motion_worlds``)."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0:
        return
    ti = x[i] + v[i]
    t[i] = ti
    d = order_bits(wp.length(ti - t_build[i]))
    k = w * slots + i % slots
    if d > partial[k, WM_DRIFT]:
        wp.atomic_max(partial, k, WM_DRIFT, d)


@wp.kernel
def strut_reach_worlds(
    concaves: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    concave_max: wp.array(dtype=wp.float32),
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
):
    """``struts.strut_reach`` with each world's concave region (worlds with ``concave_max`` < 0 have none and no
    strut test); before ``predict_worlds``."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0 or concave_max[w] < 0.0:
        return
    r, k, sp = reach_of(concaves[w], x[i], v[i], t[i], clearance[i], concave_reach[i], concave_max[w],
                        wf[w, WF_THRESHOLD])
    reach[i] = r
    concave_reach[i] = k
    speed[i] = sp


@wp.kernel
def strut_flags_worlds(
    meshes: wp.array(dtype=wp.uint64),
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
    concave_max: wp.array(dtype=wp.float32),
    max_dist: wp.array(dtype=wp.float32),
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """``struts.strut_flags`` per world (its mesh, D and tolerance; worlds without a strut test are skipped)."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0 or wf[w, WF_STRUT] < 0.0:
        return
    flag_pairs(meshes[w], t, candidates, candidate_count, i, wf[w, WF_THRESHOLD], reach, concave_reach, speed,
               wf[w, WF_STRUT], concave_max[w], max_dist[w], feature_eps, winding_accuracy, sign_mode, cut)


@wp.kernel
def build_candidates_worlds(
    grid: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    world: wp.array(dtype=wp.int32),
    rebuild: wp.array(dtype=wp.int32),
    t_build: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=wp.float32),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    overflow: wp.array(dtype=wp.int32),
):
    """Verlet candidates of each node among its own world's nodes within that world's ``radius``, for the
    worlds with ``rebuild[w]`` set (the others keep their lists); t_build = t for the nodes rebuilt.

    Layout and overflow counting as ``springs.build_candidates`` (candidate c of slot i at [c, i];
    the true count is kept past the list's S slots).
    """
    i = wp.tid()
    w = world[i]
    if rebuild[w] == 0:
        return
    t_build[i] = t[i]
    r = radius[w]
    c = collect_candidates(wp.hash_grid_query(grid, t[i], r, w), t, i, r, candidates)
    candidate_count[i] = c
    if c > candidates.shape[0]:
        wp.atomic_max(overflow, 0, c)


@wp.kernel
def gather_worlds(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    force_scale: wp.array(dtype=wp.float64),
    v: wp.array(dtype=wp.vec3),
    valence: wp.array(dtype=wp.int32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """Each node's springs (candidates within its world's D, not ``cut``: see ``strut_flags_worlds``) and their force
    sum (fixed point) into v."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0:
        return
    scale = force_scale[w]
    deg, s = candidate_forces(t, candidates, candidate_count, i, wf[w, WF_L0], wf[w, WF_THRESHOLD], wf[w, WF_K],
                              wf[w, WF_KA], scale, use_cut, cut)
    valence[i] = deg
    v[i] = v[i] + from_fixed(s, scale)


@wp.kernel
def springs_from_candidates_worlds(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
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
    w = world[i]
    if active[w] == 0:
        return
    write_candidate_springs(t, candidates, candidate_count, i, wf[w, WF_THRESHOLD], edges, edge_count, use_cut, cut)


@wp.kernel
def respond_to_boundary_worlds(
    meshes: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    max_dist: wp.array(dtype=wp.float32),
    pad_tolerance: wp.array(dtype=wp.float32),
    up: wp.vec3,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    rounds: int,
):
    """``boundary.respond_to_boundary`` with each world's mesh, pad height and tolerances."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0:
        return
    vn, c = boundary_response(meshes[w], x[i], v[i], clearance[i], up, wf[w, WF_PAD], max_dist[w], feature_eps,
                              winding_accuracy, sign_mode, rounds, pad_tolerance[w], wf[w, WF_INSET])
    v[i] = vn
    clearance[i] = c


@wp.kernel
def fold_motion_worlds(slots: int, partial: wp.array2d(dtype=wp.int32), motion: wp.array2d(dtype=wp.float32)):
    """motion[w] = the maxima of world w's partial slots, which are cleared for the next iteration (one thread a
    slot; the host zeroes ``motion`` first)."""
    k = wp.tid()
    w = k // slots
    speed = wp.cast(partial[k, WM_SPEED], wp.float32)
    drift = wp.cast(partial[k, WM_DRIFT], wp.float32)
    partial[k, WM_SPEED] = 0
    partial[k, WM_DRIFT] = 0
    if speed > motion[w, WM_SPEED]:
        wp.atomic_max(motion, w, WM_SPEED, speed)
    if drift > motion[w, WM_DRIFT]:
        wp.atomic_max(motion, w, WM_DRIFT, drift)


@wp.kernel
def move_and_damp_worlds(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    world: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    slots: int,
    partial: wp.array2d(dtype=wp.int32),
):
    """x += v, the largest |v| of world w's move into its partial slots (as ``predict_worlds``), v *= the world's
    damping. Partial slots and int32 atomics on the float bits keep a large world's maxima off one address (see
    ``integrate.move_and_damp``)."""
    i = wp.tid()
    w = world[i]
    if active[w] == 0:
        return
    vi = v[i]
    x[i] = x[i] + vi
    s = order_bits(wp.length(vi))
    k = w * slots + i % slots
    if s > partial[k, WM_SPEED]:
        wp.atomic_max(partial, k, WM_SPEED, s)
    v[i] = vi * wf[w, WF_DAMPING]


@wp.func
def flush_valence(stats: wp.array2d(dtype=wp.int32), w: int, s: int, lo: int, hi: int, below: int, above: int):
    wp.atomic_add(stats, w, WS_DEGREE_SUM, s)
    if below > 0:
        wp.atomic_add(stats, w, WS_BELOW, below)
    if above > 0:
        wp.atomic_add(stats, w, WS_ABOVE, above)
    if lo < stats[w, WS_MIN]:
        wp.atomic_min(stats, w, WS_MIN, lo)
    if hi > stats[w, WS_MAX]:
        wp.atomic_max(stats, w, WS_MAX, hi)
    return 0


@wp.kernel
def valence_stats_worlds(
    valence: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
    band: wp.array2d(dtype=wp.int32),
    n: int,
    stride: int,
    stats: wp.array2d(dtype=wp.int32),
):
    """Per world: min and max valence, valence sum, nodes below / above its band (``band[w]`` = min, max).

    Grid-stride as ``reduce.valence_stats``; a thread folds its nodes while they belong to one world
    and adds the partial result with atomics when the world changes, so one world of N nodes costs
    what the single-world reduction costs. The host seeds min and max.
    """
    b = wp.tid()
    i = b
    w = int(-1)
    s = int(0)
    lo = int(2147483647)
    hi = int(0)
    below = int(0)
    above = int(0)
    band_min = int(0)
    band_max = int(0)
    while i < n:
        wi = world[i]
        if wi != w:
            if w >= 0:
                flush_valence(stats, w, s, lo, hi, below, above)
            w = wi
            s = int(0)
            lo = int(2147483647)
            hi = int(0)
            below = int(0)
            above = int(0)
            band_min = band[w, 0]
            band_max = band[w, 1]
        s, lo, hi, below, above = fold_valence(valence[i], band_min, band_max, s, lo, hi, below, above)
        i += stride
    if w >= 0:
        flush_valence(stats, w, s, lo, hi, below, above)


@wp.kernel
def gaussian_kick_worlds(
    v: wp.array(dtype=wp.vec3),
    ids: wp.array(dtype=wp.int32),
    world: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    seed: wp.array(dtype=wp.int32),
):
    """``integrate.gaussian_kick`` per world (sigma[w] = 0: no kick), the stream following the world's node id."""
    i = wp.tid()
    w = world[i]
    s = sigma[w]
    if s > 0.0:
        state = wp.rand_init(seed[w], ids[i] - start[w])
        g = wp.vec3(wp.randn(state), wp.randn(state), wp.randn(state))
        v[i] = v[i] + s * g


@wp.kernel
def cell_keys_worlds(
    p: wp.array(dtype=wp.vec3),
    world: wp.array(dtype=wp.int32),
    origin: wp.vec3,
    inv_cell: float,
    dim_x: int,
    dim_y: int,
    dim_z: int,
    keys: wp.array(dtype=wp.int32),
    slots: wp.array(dtype=wp.int32),
):
    """keys[i] = world-major cell index of p[i] (the slots of a world stay one contiguous range); slots[i] = i."""
    i = wp.tid()
    keys[i] = world[i] * (dim_x * dim_y * dim_z) + cell_index(p[i], origin, inv_cell, dim_x, dim_y, dim_z)
    slots[i] = i


@wp.kernel
def stats_rows(stats: wp.array(dtype=wp.int32), counts: wp.array2d(dtype=wp.int32),
               motion: wp.array2d(dtype=wp.float32)):
    """One lattice's reductions (``stats`` of ``reduce.valence_stats``) as the one row of a worlds stepper's: valence
    min, max, sum, below and above the band (WS columns), the largest speed and drift (WM)."""
    counts[0, WS_MIN] = stats[1]
    counts[0, WS_MAX] = stats[2]
    counts[0, WS_DEGREE_SUM] = stats[3]
    counts[0, WS_BELOW] = stats[4]
    counts[0, WS_ABOVE] = stats[5]
    motion[0, WM_SPEED] = wp.cast(stats[6], wp.float32)
    motion[0, WM_DRIFT] = wp.cast(stats[7], wp.float32)
