"""Spring forces (thesis section 3.2, Appendix I.4) summed per node with atomics."""

import warp as wp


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


@wp.kernel
def accumulate_spring_forces(
    t: wp.array(dtype=wp.vec3),
    edges: wp.array(dtype=wp.vec2i),
    l0: float,
    threshold: float,
    k: float,
    k_a: float,
    f: wp.array(dtype=wp.vec3),
):
    """One thread per spring: equal and opposite forces on both ends, added to ``f``."""
    e = wp.tid()
    ij = edges[e]
    i = ij[0]
    j = ij[1]
    delta = t[i] - t[j]
    d = wp.length(delta)
    if d > 0.0:
        u = delta / d
        fi = spring_magnitude(d, l0, threshold, k, k_a) * u
        wp.atomic_add(f, i, fi)
        wp.atomic_sub(f, j, fi)


@wp.kernel
def add_forces_to_velocity(f: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3)):
    """Massless nodes: a force is a displacement per iteration, added to the velocity."""
    i = wp.tid()
    v[i] = v[i] + f[i]
