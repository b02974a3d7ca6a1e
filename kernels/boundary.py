"""Envelope and pad response (Appendix I.5): perfectly inelastic stop on the surface.

Inside/outside uses the winding number (robust near edges and vertices, unlike the
normal-based sign). A conservative clearance per node (a lower bound of its distance
to the surface) skips the mesh query whenever the move is shorter than the clearance:
such a move cannot cross the surface, so the result is exact.
"""

import warp as wp


@wp.func
def clamp_below(p: wp.vec3, up: wp.vec3, pad_height: float):
    h = wp.dot(p, up)
    if h > pad_height:
        return p - (h - pad_height) * up
    return p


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
    rounds: int,
    pad_tolerance: float,
):
    """Bring p = x + v into the envelope and below the pad plane (up . p <= pad_height).

    The feasible set is the mesh's volume cut by the pad's half-space; the response is found by
    alternating projections (pad, then mesh), at most ``rounds`` times, until the point is within
    ``pad_tolerance`` of the pad's side; the last projection is always the mesh's, so the node is
    never left outside the envelope. The response is added to ``v`` (perfectly inelastic stop).
    ``clearance`` is updated to a lower bound of the new position's distance to the mesh surface
    (0 where it was projected onto it).
    """
    i = wp.tid()
    xi = x[i]
    p = clamp_below(xi + v[i], up, pad_height)
    step = wp.length(p - xi)
    c = clearance[i]
    if step < c:
        clearance[i] = c - step
    else:
        for _r in range(rounds):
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
            if wp.dot(p, up) <= pad_height + pad_tolerance:
                break
            p = clamp_below(p, up, pad_height)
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
