"""Spring forces (thesis section 3.2, Appendix I.4), gathered per node from its Verlet candidates.

The gather pass sums a node's spring forces in 64-bit fixed point (``force_scale`` units per scene
unit, a power of two): integer sums do not depend on the order of the springs, so a node's force is
the same whatever the order of its candidate list, the slot order or the other worlds of a batch.
"""

import warp as wp

from .rows import CUT_ALL, CUT_NONE, WF_K, WF_KA, WF_L0, WF_THRESHOLD, world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.func
def spring_magnitude(d: float, l0: float, threshold: float, k: float, k_a: float):
    """Signed force magnitude along the unit vector from the partner to the node.

    Positive repels (d < l0), negative attracts. The attraction is tent-shaped: it
    rises as ``k_a (d - l0)`` up to the midpoint ``m = (l0 + D) / 2`` and falls as
    ``k_a (D - d)`` to zero at the threshold D.
    """
    m = 0.5 * (l0 + threshold)
    s = float(0.0)
    if d < l0:
        s = k * (l0 - d)
    elif d <= m:
        s = -k_a * (d - l0)
    elif d <= threshold:
        s = -k_a * (threshold - d)
    return s


@wp.func
def spring_force(delta: wp.vec3, l0: float, threshold: float, k: float, k_a: float):
    """The force on a spring's end at +delta from its partner (delta = its position minus the partner's)."""
    d = wp.length(delta)
    if d > 0.0:
        return (spring_magnitude(d, l0, threshold, k, k_a) / d) * delta
    return wp.vec3(0.0, 0.0, 0.0)


@wp.func
def contact_force(delta: wp.vec3, l0: float, k: float):
    """The repulsion alone, ``k (l0 - d)`` below l0: what a pair within D whose segment leaves the envelope feels
    (it makes no strut, so the nodes keep their spacing across a concave edge or a cavity without joining)."""
    d = wp.length(delta)
    if d > 0.0 and d < l0:
        return (k * (l0 - d) / d) * delta
    return wp.vec3(0.0, 0.0, 0.0)


vec3l = wp.types.vector(3, wp.int64)
"""A fixed-point force (int64 per axis)."""


@wp.func
def to_fixed(f: wp.vec3, force_scale: wp.float64):
    """``f`` in fixed point: round(f * force_scale) per axis (exact scaling: force_scale is a power of two)."""
    return vec3l(wp.int64(wp.round(wp.float64(f[0]) * force_scale)), wp.int64(wp.round(wp.float64(f[1]) * force_scale)),
                 wp.int64(wp.round(wp.float64(f[2]) * force_scale)))


@wp.func
def from_fixed(s: vec3l, force_scale: wp.float64):
    """The vec3 of a fixed-point sum."""
    return wp.vec3(wp.float32(wp.float64(s[0]) / force_scale), wp.float32(wp.float64(s[1]) / force_scale),
                   wp.float32(wp.float64(s[2]) / force_scale))


@wp.func
def candidate_forces(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    i: int,
    l0: float,
    threshold: float,
    k: float,
    k_a: float,
    force_scale: wp.float64,
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """(node i's springs among its Verlet candidates within ``threshold``, their force sum in fixed point). With
    ``use_cut``, a candidate whose ``cut`` is CUT_ALL (its segment leaves the envelope: ``struts.strut_flags``)
    makes no spring and repels alone; one in part cut is a spring whose pull is the rest."""
    p = t[i]
    r2 = threshold * threshold
    deg = int(0)
    s = vec3l()
    for c in range(candidate_count[i]):
        delta = p - t[candidates[c, i]]
        if wp.dot(delta, delta) <= r2:
            part = CUT_NONE
            if use_cut != 0:
                part = cut[c, i]
            if part == CUT_NONE:
                deg += 1
                s = s + to_fixed(spring_force(delta, l0, threshold, k, k_a), force_scale)
            elif part == CUT_ALL:
                s = s + to_fixed(contact_force(delta, l0, k), force_scale)
            else:  # a strut fading out (``struts.flag_pairs``): still a strut, its pull in part
                deg += 1
                pull = 1.0 - float(part) / float(CUT_ALL)
                s = s + to_fixed(spring_force(delta, l0, threshold, k, pull * k_a), force_scale)
    return deg, s


@wp.kernel
def gather(
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    force_scale: wp.array(dtype=wp.float64),
    v: wp.array(dtype=wp.vec3),
    valence: wp.array(dtype=wp.int32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
):
    """Each node's springs (candidates within its world's D, not ``cut``: see ``strut_flags``) and their force
    sum (fixed point) into v."""
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    scale = force_scale[w]
    deg, s = candidate_forces(t, candidates, candidate_count, i, wf[w, WF_L0], wf[w, WF_THRESHOLD], wf[w, WF_K],
                              wf[w, WF_KA], scale, use_cut, cut)
    valence[i] = deg
    v[i] = v[i] + from_fixed(s, scale)
