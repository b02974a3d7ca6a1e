"""Runtime invariants, checked every few iterations: finite state, every node inside the envelope and below the pad.

Independent of the boundary kernel on purpose: the inside test here is the winding number
everywhere (robust at edges and vertices), with no clearance shortcut.
"""

import warp as wp

FINITE_BAD_X = wp.constant(0)
FINITE_BAD_V = wp.constant(1)
FINITE_FIRST = wp.constant(2)


@wp.kernel
def check_finite(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.int32)):
    """out[0] += nodes with a non-finite position, out[1] += with a non-finite velocity, out[2] = min bad index.

    The host seeds out = [0, 0, INT32_MAX].
    """
    i = wp.tid()
    bad_x = not wp.isfinite(x[i])
    bad_v = not wp.isfinite(v[i])
    if bad_x:
        wp.atomic_add(out, FINITE_BAD_X, 1)
    if bad_v:
        wp.atomic_add(out, FINITE_BAD_V, 1)
    if bad_x or bad_v:
        wp.atomic_min(out, FINITE_FIRST, i)


@wp.kernel
def check_inside(
    mesh: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    up: wp.vec3,
    pad_height: float,
    tolerance: float,
    max_dist: float,
    winding_accuracy: float,
    count: wp.array(dtype=wp.int32),
    excess: wp.array(dtype=wp.float32),
    first: wp.array(dtype=wp.int32),
):
    """Nodes farther than ``tolerance`` outside the envelope or above the pad plane (up . x <= pad_height).

    count[0] += such nodes; excess[0] = the largest distance outside (scene units; ``max_dist`` for a node farther
    than it from every face); first[0] = the smallest such index (the host seeds 0, 0.0, INT32_MAX). A node within
    ``tolerance`` of the surface passes without the winding-number query.
    """
    i = wp.tid()
    p = x[i]
    out = wp.dot(p, up) - pad_height
    q = wp.mesh_query_point_no_sign(mesh, p, max_dist)
    if q.result:
        d = wp.length(p - wp.mesh_eval_position(mesh, q.face, q.u, q.v))
        if d > tolerance:
            w = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist, winding_accuracy, 0.5)
            if w.result and w.sign > 0.0:
                out = wp.max(out, d)
    else:  # farther than max_dist (several envelope diagonals) from every face: outside by at least that
        out = wp.max(out, max_dist)
    if out > tolerance:
        wp.atomic_add(count, 0, 1)
        wp.atomic_max(excess, 0, out)
        wp.atomic_min(first, 0, i)
