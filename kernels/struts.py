"""Struts stay inside: a spring exists only where the segment between its nodes lies inside the envelope.

The strut test (:func:`flag_pairs`, once a pair of the Verlet list per iteration, one world or many) asks
:func:`strut_inside` of each pair within D. The answer depends only on the pair's temporary positions (and
the mesh), computed from the lower node index to the higher, so both ends of a spring, and every pass of one
iteration, decide alike. Most pairs pay nothing: a convex envelope has no test (``tolerance`` < 0); a segment
within the clearance ball of one of its ends cannot leave; nor can one with an end farther than its length
from the concave region (``Envelope.concave_region``: the part of the surface that has surface in front of it
within reach), nor one within the ball of half its length around its midpoint when that ball is clear of the
surface. The others are tested up to ``tolerance`` (scene units): the midpoint's side and depth, then the parts
of the segment outside, bounded by ray casts, walked for their depth.
"""

import warp as wp

from .boundary import closest_signed
from .rows import CUT_ALL, CUT_NONE, WF_LOOK_AHEAD, WF_STRUT, WF_STRUT_FADE, WF_THRESHOLD, world_of

# no gradients are taken: no adjoint code; loops not unrolled (fade_depth's 16 samples and 10 refinements would each
# inline a mesh query: unrolled, the module is ~8 times the code and its CUDA compile takes minutes)
wp.set_module_options({"enable_backward": False, "max_unroll": 1})


@wp.func
def outside_depth(mesh: wp.uint64, p: wp.vec3, max_dist: float, feature_eps: float, winding_accuracy: float,
                  sign_mode: int):
    """(distance from p to the surface, the same signed: > 0 outside)."""
    q = closest_signed(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
    r = wp.length(wp.vec3(q[0], q[1], q[2]) - p)
    return r, wp.where(q[3] > 0.0, r, -r)


INTERVAL_STEPS = wp.constant(256)
"""Most depth samples of a part of a segment (the walk's step is at least the part's length / INTERVAL_STEPS; a strut
within the threshold is some 40 tolerances long at the defaults, and the walk's steps are at least 2 tolerances)."""


@wp.func
def interval_leaves(mesh: wp.uint64, p: wp.vec3, u: wp.vec3, lo: float, hi: float, tolerance: float, max_dist: float,
                    feature_eps: float, winding_accuracy: float, sign_mode: int):
    """Whether a point of the part p + s u, lo < s < hi, lies more than ``tolerance`` outside. Walked from lo by
    steps of 2 tolerance - depth (depth signed, < 0 inside): the depth is 1-Lipschitz along the line, so a point
    deeper than 2 tolerance has every point within a tolerance of it deeper than one, and no step jumps that
    stretch; a step from a point inside skips what lies within its distance to the surface. A part is cut only
    where a sample lies more than ``tolerance`` outside."""
    leaves = bool(False)
    s = lo
    least = (hi - lo) / float(INTERVAL_STEPS)
    while s < hi and not leaves:
        r, depth = outside_depth(mesh, p + s * u, max_dist, feature_eps, winding_accuracy, sign_mode)
        if depth > tolerance:
            leaves = True
        s += wp.max(2.0 * tolerance - depth, least)
    return leaves


@wp.func
def first_hit(mesh: wp.uint64, p: wp.vec3, u: wp.vec3, length: float):
    """Distance along u from p to the first surface crossing within ``length`` (``length`` if none)."""
    t = length
    q = wp.mesh_query_ray(mesh, p, u, length)
    if q.result:
        t = q.t
    return t


@wp.func
def half_leaves(mesh: wp.uint64, m: wp.vec3, end: wp.vec3, half: float, tolerance: float, max_dist: float,
                feature_eps: float, winding_accuracy: float, sign_mode: int):
    """Whether the part of a segment from ``m`` (inside or on the surface: the midpoint, or a crossing) to ``end``,
    ``half`` long, passes more than ``tolerance`` outside. The part outside begins at the first surface crossing
    from m towards the end; it ends where the first crossing from the end towards m leaves the solid (a hit on a
    face's back), or at the end itself where that crossing enters it (the end lies outside, or on the surface with
    the segment leaving through its face). That part is sampled; a point of it lies no deeper than its distance to
    the crossing it begins at (the signed distance changes by at most the distance moved), so a part within
    ``tolerance`` of it, as where the end sits on the surface, is not."""
    if half <= tolerance:
        return False
    u = (end - m) / half
    if not wp.mesh_query_ray_anyhit(mesh, m, u, half - tolerance):
        return False
    out = first_hit(mesh, m, u, half)
    hi = half
    back = wp.mesh_query_ray(mesh, end, -u, half)
    if back.result and back.sign < 0.0:
        hi = half - back.t
    if hi - out <= tolerance:
        return False
    return interval_leaves(mesh, m, u, out, hi, tolerance, max_dist, feature_eps, winding_accuracy, sign_mode)


@wp.func
def strut_inside(
    mesh: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
    i: int,
    j: int,
    tolerance: float,
    concave_max: float,
    max_dist: float,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
):
    """Whether the segment between the temporary positions of nodes i and j stays inside the envelope, up to
    ``tolerance`` (< 0: no test). ``reach`` and ``concave_reach`` (from ``strut_reach``) bound the distance of each
    t to the surface and to the concave region; ``speed`` is |t - x|, x the node's position (inside).

    A segment within the clearance ball of an end (reach >= its length) is inside. One whose ends lie within the
    tolerance of their positions x (speed), with an end farther than its length (and thrice the tolerance) from the
    concave region, is within the tolerance of the segment between the x, which cannot leave (valid for lengths up
    to ``concave_max``). Otherwise the full test."""
    if tolerance < 0.0:
        return True
    a = wp.min(i, j)
    b = wp.max(i, j)
    ta = t[a]
    tb = t[b]
    d = wp.length(tb - ta)
    if wp.max(reach[a], reach[b]) >= d or d == 0.0:
        return True
    far = d + 3.0 * tolerance
    if far <= concave_max and wp.max(speed[a], speed[b]) <= tolerance and wp.max(concave_reach[a],
                                                                                 concave_reach[b]) > far:
        return True
    m = 0.5 * (ta + tb)
    half = 0.5 * d
    r, depth = outside_depth(mesh, m, max_dist, feature_eps, winding_accuracy, sign_mode)
    if depth > tolerance:
        return False
    if r >= half and depth < 0.0:
        return True
    if r <= tolerance:
        # the midpoint on the surface or near it, as where a strut lies in a face's plane between nodes pressed on
        # it: casts along the face graze its edges (a hair to either side decides whether a wall beside an opening
        # is hit), so the whole segment is walked for its depth instead
        return not interval_leaves(mesh, m, (tb - ta) / d, -half, half, tolerance, max_dist, feature_eps,
                                   winding_accuracy, sign_mode)
    if half_leaves(mesh, m, ta, half, tolerance, max_dist, feature_eps, winding_accuracy, sign_mode):
        return False
    return not half_leaves(mesh, m, tb, half, tolerance, max_dist, feature_eps, winding_accuracy, sign_mode)


FADE_SAMPLES = wp.constant(16)
"""Points of a segment at which :func:`fade_depth` looks for its depth outside (the ends excluded)."""
FADE_REFINE = wp.constant(10)
"""Golden-section steps of :func:`fade_depth` around its deepest sample (its bracket shrinks 0.618 a step)."""


@wp.func
def depth_at(mesh: wp.uint64, ta: wp.vec3, tb: wp.vec3, s: float, max_dist: float, feature_eps: float,
             winding_accuracy: float, sign_mode: int):
    r, d = outside_depth(mesh, ta + s * (tb - ta), max_dist, feature_eps, winding_accuracy, sign_mode)
    return d


@wp.func
def fade_depth(mesh: wp.uint64, ta: wp.vec3, tb: wp.vec3, max_dist: float, feature_eps: float,
               winding_accuracy: float, sign_mode: int):
    """How deep outside the envelope a segment passes (signed: < 0 all inside): the deepest of FADE_SAMPLES evenly
    spaced points, refined by a golden-section search between its neighbours, so that it follows the segment's
    deepest point as the ends move, not the samples."""
    step = 1.0 / float(FADE_SAMPLES + 1)
    best = float(0.5)
    deepest = depth_at(mesh, ta, tb, best, max_dist, feature_eps, winding_accuracy, sign_mode)
    for k in range(1, FADE_SAMPLES + 1):
        s = float(k) * step
        d = depth_at(mesh, ta, tb, s, max_dist, feature_eps, winding_accuracy, sign_mode)
        if d > deepest:
            deepest = d
            best = s
    lo = wp.max(best - step, 0.0)
    hi = wp.min(best + step, 1.0)
    g = 0.6180339887
    a = hi - g * (hi - lo)
    b = lo + g * (hi - lo)
    da = depth_at(mesh, ta, tb, a, max_dist, feature_eps, winding_accuracy, sign_mode)
    db = depth_at(mesh, ta, tb, b, max_dist, feature_eps, winding_accuracy, sign_mode)
    for _ in range(FADE_REFINE):
        if da > db:
            hi = b
            b = a
            db = da
            a = hi - g * (hi - lo)
            da = depth_at(mesh, ta, tb, a, max_dist, feature_eps, winding_accuracy, sign_mode)
        else:
            lo = a
            a = b
            da = db
            b = lo + g * (hi - lo)
            db = depth_at(mesh, ta, tb, b, max_dist, feature_eps, winding_accuracy, sign_mode)
    return wp.max(deepest, wp.max(da, db))


@wp.func
def flag_pairs(
    mesh: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    i: int,
    threshold: float,
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
    tolerance: float,
    fade: float,
    concave_max: float,
    max_dist: float,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """For node i's candidates j > i within ``threshold``: the part of their spring's pull the strut test takes
    away (``cut``, in CUT_ALL-ths), written at both ends' candidate slots (j's slot of i found by a scan of its
    list, which holds i: the list is symmetric). One test per pair, by its lower node. CUT_NONE where the segment
    stays inside up to ``tolerance`` (:func:`strut_inside`), CUT_ALL where it leaves by more than ``fade``; between
    the two (with ``fade`` > ``tolerance``), in proportion to its depth outside (:func:`fade_depth`)."""
    p = t[i]
    r2 = threshold * threshold
    for c in range(candidate_count[i]):
        j = candidates[c, i]
        if j > i:
            delta = p - t[j]
            if wp.dot(delta, delta) <= r2:
                flag = CUT_NONE
                if not strut_inside(mesh, t, reach, concave_reach, speed, i, j, tolerance, concave_max, max_dist,
                                    feature_eps, winding_accuracy, sign_mode):
                    flag = CUT_ALL
                    if fade > tolerance and strut_inside(mesh, t, reach, concave_reach, speed, i, j, fade,
                                                         concave_max, max_dist, feature_eps, winding_accuracy,
                                                         sign_mode):
                        depth = fade_depth(mesh, t[i], t[j], max_dist, feature_eps, winding_accuracy, sign_mode)
                        part = wp.clamp((depth - tolerance) / (fade - tolerance), 0.0, 1.0)
                        flag = wp.int8(wp.round(part * float(CUT_ALL)))
                cut[c, i] = flag
                for k in range(candidate_count[j]):
                    if candidates[k, j] == i:
                        cut[k, j] = flag


@wp.func
def reach_of(concave: wp.uint64, xi: wp.vec3, vi: wp.vec3, t_old: wp.vec3, c: float, k: float, concave_max: float,
             threshold: float):
    """(lower bound of the distance from t = xi + vi to the surface, the same to the concave region, |vi|): see
    ``strut_reach``."""
    ti = xi + vi
    k = k - wp.length(ti - t_old)
    if k <= wp.min(threshold, concave_max):
        k = 2.0 * concave_max
        q = wp.mesh_query_point_no_sign(concave, ti, 2.0 * concave_max)
        if q.result:
            k = wp.length(wp.mesh_eval_position(concave, q.face, q.u, q.v) - ti)
    s = wp.length(vi)
    return c - s, k, s


@wp.kernel
def faces_facing(
    grid: wp.uint64,
    vertices: wp.array(dtype=wp.vec3),
    centres: wp.array(dtype=wp.vec3),
    normals: wp.array(dtype=wp.vec3),
    radius: float,
    eps: float,
    facing: wp.array(dtype=wp.int32),
):
    """facing[f] = 1 where a vertex within ``radius`` of face f's centre lies more than ``eps`` in front of its
    plane (the hash grid holds the vertices)."""
    f = wp.tid()
    c = centres[f]
    n = normals[f]
    r2 = radius * radius
    found = int(0)
    query = wp.hash_grid_query(grid, c, radius)
    k = int(0)
    while wp.hash_grid_query_next(query, k):
        d = vertices[k] - c
        if wp.dot(d, d) <= r2 and wp.dot(d, n) > eps:
            found = 1
    facing[f] = found


@wp.kernel
def strut_reach(
    concaves: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    concave_max: wp.array(dtype=wp.float32),
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
):
    """Before the springs' positions t = x + a v are predicted (t still holds the last ones; a = ``WF_LOOK_AHEAD``,
    here folded into v): reach[i] = clearance - |v|, a lower bound of the distance of the new t to the surface;
    concave_reach[i], a lower bound of its distance to the world's concave region (``concaves[w]``), carried from
    the last t less the drift and queried again where it falls to the iteration's D (or ``concave_max``) or below:
    the strut test needs it only above D; speed[i] = |v|. All are set before any spring pass, so every pass of the
    iteration decides alike. Worlds with ``concave_max`` < 0 have no concave region and no strut test."""
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0 or concave_max[w] < 0.0:
        return
    r, k, sp = reach_of(concaves[w], x[i], v[i] * wf[w, WF_LOOK_AHEAD], t[i], clearance[i], concave_reach[i],
                        concave_max[w],
                        wf[w, WF_THRESHOLD])
    reach[i] = r
    concave_reach[i] = k
    speed[i] = sp


@wp.kernel
def strut_flags(
    meshes: wp.array(dtype=wp.uint64),
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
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
    """The strut test of every pair within D of the Verlet list, once a pair (``flag_pairs``, with the world's
    mesh, D and tolerance), before the gather pass and a snapshot's strut pass read it; worlds without a strut
    test are skipped."""
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0 or wf[w, WF_STRUT] < 0.0:
        return
    flag_pairs(meshes[w], t, candidates, candidate_count, i, wf[w, WF_THRESHOLD], reach, concave_reach, speed,
               wf[w, WF_STRUT], wf[w, WF_STRUT_FADE], concave_max[w], max_dist[w], feature_eps, winding_accuracy,
               sign_mode, cut)
