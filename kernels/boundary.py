"""Envelope and pad response (Appendix I.5): perfectly inelastic stop on the surface.

Inside/outside uses the winding number (robust near edges and vertices, unlike the
normal-based sign). A conservative clearance per node (a lower bound of its distance
to the surface) skips the mesh query whenever the move is shorter than the clearance:
such a move cannot cross the surface, so the result is exact.
"""

import warp as wp


@wp.kernel
def respond_to_boundary(
    mesh: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    up: wp.vec3,
    pad_height: float,
    max_dist: float,
    winding_accuracy: float,
):
    """Clamp p = x + v below the pad plane (up . p <= pad_height), then inside the mesh.

    The response is added to ``v``, so that x + v lands on the pad plane or on the closest
    surface point. ``clearance`` is updated to a lower bound of the new position's distance
    to the mesh surface (0 where it was projected onto it).
    """
    i = wp.tid()
    xi = x[i]
    p = xi + v[i]
    h = wp.dot(p, up)
    if h > pad_height:
        p = p - (h - pad_height) * up
    step = wp.length(p - xi)
    c = clearance[i]
    if step < c:
        clearance[i] = c - step
    else:
        q = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist, winding_accuracy, 0.5)
        if q.result:
            cp = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
            if q.sign >= 0.0:
                p = cp
                clearance[i] = 0.0
            else:
                clearance[i] = wp.length(cp - p)
        else:
            clearance[i] = 0.0
    v[i] = p - xi


@wp.kernel
def classify_inside(
    mesh: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    max_dist: float,
    winding_accuracy: float,
    inside: wp.array(dtype=wp.int32),
):
    """inside[i] = 1 where the winding number puts points[i] inside the mesh, else 0."""
    i = wp.tid()
    q = wp.mesh_query_point_sign_winding_number(mesh, points[i], max_dist, winding_accuracy, 0.5)
    r = int(0)
    if q.result and q.sign < 0.0:
        r = 1
    inside[i] = r
