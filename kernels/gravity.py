"""The thesis's dynamic gravity test (Appendix I.10), in float64.

Rest lengths are the struts' lengths at the start; every strut is a linear spring of
stiffness ``k`` in tension and compression alike; no velocity is carried, so each
iteration a node moves by the sum of its strut forces plus gravity, then is clamped
to a floor plane. Host wrapper: :func:`warp_lattice.analysis.structure.dynamic_gravity_test`.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.kernel
def strut_lengths(x: wp.array(dtype=wp.vec3d), edges: wp.array(dtype=wp.vec2i), out: wp.array(dtype=wp.float64)):
    """One thread per strut: its current length (the rest length when called before the run)."""
    e = wp.tid()
    ij = edges[e]
    out[e] = wp.length(x[ij[1]] - x[ij[0]])


@wp.kernel
def accumulate_strut_forces(
    x: wp.array(dtype=wp.vec3d),
    edges: wp.array(dtype=wp.vec2i),
    rest: wp.array(dtype=wp.float64),
    k: wp.float64,
    f: wp.array(dtype=wp.vec3d),
):
    """One thread per strut: ``k (d - rest)`` along the strut, equal and opposite, added to ``f``.

    A stretched strut (d > rest) pulls its ends together, a compressed one pushes them apart.
    """
    e = wp.tid()
    ij = edges[e]
    i = ij[0]
    j = ij[1]
    delta = x[j] - x[i]
    d = wp.length(delta)
    if d > wp.float64(0.0):
        fi = (k * (d - rest[e]) / d) * delta
        wp.atomic_add(f, i, fi)
        wp.atomic_sub(f, j, fi)


@wp.kernel
def gravity_floor_move(
    x: wp.array(dtype=wp.vec3d),
    f: wp.array(dtype=wp.vec3d),
    gravity: wp.float64,
    floor_z: wp.float64,
):
    """One thread per node: move by ``f`` plus ``gravity`` along -Z, clamp to ``floor_z``, then clear ``f``.

    The floor is the thesis's collision plane: a node that would pass it stops on it and
    keeps its horizontal move (no friction).
    """
    i = wp.tid()
    p = x[i] + f[i]
    z = p[2] - gravity
    if z < floor_z:
        z = floor_z
    x[i] = wp.vec3d(p[0], p[1], z)
    f[i] = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
