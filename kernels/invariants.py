"""Runtime invariants of 1..B worlds, checked every few iterations: finite state, every node inside its world's
envelope and below its pad.

Independent of the boundary kernel on purpose: the inside test here is the winding number
everywhere (robust at edges and vertices), with no clearance shortcut.
"""

import warp as wp

from .rows import world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

FINITE_BAD_X = wp.constant(0)
FINITE_BAD_V = wp.constant(1)
FINITE_FIRST = wp.constant(2)


@wp.kernel
def check_finite(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), start: wp.array(dtype=wp.int32),
                 out: wp.array2d(dtype=wp.int32)):
    """Per world w (slots start[w]:start[w + 1]): out[w, 0] += nodes with a non-finite position, out[w, 1] += with a
    non-finite velocity, out[w, 2] = the smallest such slot.

    The host seeds each row [0, 0, INT32_MAX].
    """
    i = wp.tid()
    bad_x = not wp.isfinite(x[i])
    bad_v = not wp.isfinite(v[i])
    if bad_x or bad_v:
        w = world_of(start, i)
        if bad_x:
            wp.atomic_add(out, w, FINITE_BAD_X, 1)
        if bad_v:
            wp.atomic_add(out, w, FINITE_BAD_V, 1)
        wp.atomic_min(out, w, FINITE_FIRST, i)


@wp.kernel
def check_inside(
    meshes: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    want: wp.array(dtype=wp.int32),
    up: wp.vec3,
    pad_height: wp.array(dtype=wp.float32),
    tolerance: wp.array(dtype=wp.float32),
    max_dist: wp.array(dtype=wp.float32),
    winding_accuracy: float,
    count: wp.array(dtype=wp.int32),
    excess: wp.array(dtype=wp.float32),
    first: wp.array(dtype=wp.int32),
):
    """Nodes of the worlds with ``want[w]`` farther than ``tolerance[w]`` outside their envelope or above their pad
    plane (up . x <= pad_height[w]).

    Per world: count[w] += such nodes; excess[w] = the largest distance outside (scene units; ``max_dist[w]`` for a
    node farther than it from every face); first[w] = the smallest such slot (the host seeds 0, 0.0, INT32_MAX). A
    node within the tolerance of the surface passes without the winding-number query.
    """
    i = wp.tid()
    w = world_of(start, i)
    if want[w] == 0:
        return
    mesh = meshes[w]
    p = x[i]
    far = max_dist[w]
    tol = tolerance[w]
    out = wp.dot(p, up) - pad_height[w]
    q = wp.mesh_query_point_no_sign(mesh, p, far)
    if q.result:
        d = wp.length(p - wp.mesh_eval_position(mesh, q.face, q.u, q.v))
        if d > tol:
            s = wp.mesh_query_point_sign_winding_number(mesh, p, far, winding_accuracy, 0.5)
            if s.result and s.sign > 0.0:
                out = wp.max(out, d)
    else:  # farther than max_dist (several envelope diagonals) from every face: outside by at least that
        out = wp.max(out, far)
    if out > tol:
        wp.atomic_add(count, w, 1)
        wp.atomic_max(excess, w, out)
        wp.atomic_min(first, w, i)
