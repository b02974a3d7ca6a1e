"""Envelope and pad response (Appendix I.5): perfectly inelastic stop on the surface.

Inside or outside is decided at the closest surface point. Where that point lies well inside
a face (every barycentric weight above ``feature_eps``), p - closest is along the face's
normal and the normal's sign is exact; near an edge or a vertex, where the face-normal sign
fails (Warp issue 1836: a tetrahedron's sharp edges), the winding number decides
(``sign_mode`` 0, "hybrid"). ``sign_mode`` 1 uses the winding number everywhere. A
conservative clearance per node (a lower bound of its distance to the surface) skips the mesh
query whenever the move is shorter than the clearance: such a move cannot cross the surface,
so the result stays exact.
"""

import warp as wp

from .rows import WF_INSET, WF_PAD, world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

SIGN_HYBRID = wp.constant(0)
SIGN_WINDING = wp.constant(1)


FAR = wp.constant(1.0e18)
"""A query reach beyond any scene (its square stays finite in float32)."""


@wp.func
def clamp_below(p: wp.vec3, up: wp.vec3, pad_height: float):
    h = wp.dot(p, up)
    if h > pad_height:
        return p - (h - pad_height) * up
    return p


@wp.func
def closest_signed_normal(mesh: wp.uint64, p: wp.vec3, max_dist: float, feature_eps: float, winding_accuracy: float,
                          sign_mode: int):
    """(closest surface point, side, the closest face's outward normal): side > 0 outside, < 0 inside.

    A point farther than ``max_dist`` (several envelope diagonals) from every face is outside: its closest point is
    then found at any distance, so a node flung that far is brought back like any other (side 0 and a zero normal
    only for a mesh without faces)."""
    side = float(0.0)
    cp = p
    normal = wp.vec3(0.0, 0.0, 0.0)
    q = wp.mesh_query_point_no_sign(mesh, p, max_dist)
    if q.result:
        cp = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        normal = wp.mesh_eval_face_normal(mesh, q.face)
        interior = wp.min(wp.min(q.u, q.v), 1.0 - q.u - q.v) > feature_eps
        if sign_mode == SIGN_HYBRID and interior:
            side = wp.where(wp.dot(p - cp, normal) > 0.0, 1.0, -1.0)
        else:
            w = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist, winding_accuracy, 0.5)
            if w.result:
                cp = wp.mesh_eval_position(mesh, w.face, w.u, w.v)
                normal = wp.mesh_eval_face_normal(mesh, w.face)
                side = wp.where(w.sign >= 0.0, 1.0, -1.0)
    else:
        f = wp.mesh_query_point_no_sign(mesh, p, FAR)
        if f.result:
            cp = wp.mesh_eval_position(mesh, f.face, f.u, f.v)
            normal = wp.mesh_eval_face_normal(mesh, f.face)
            side = 1.0
    return cp, side, normal


@wp.func
def closest_signed(mesh: wp.uint64, p: wp.vec3, max_dist: float, feature_eps: float, winding_accuracy: float,
                   sign_mode: int):
    """(closest surface point, side) as a vec4: side > 0 outside, < 0 inside (``closest_signed_normal``)."""
    cp, side, normal = closest_signed_normal(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
    return wp.vec4(cp[0], cp[1], cp[2], side)


@wp.func
def free_move(xi: wp.vec3, vi: wp.vec3, up: wp.vec3, pad_height: float):
    """(p = xi + vi clamped below the pad, |p - xi|): where the node goes if the mesh is not in the way."""
    p = clamp_below(xi + vi, up, pad_height)
    return p, wp.length(p - xi)


@wp.func
def needs_mesh(step: float, c: float):
    """Whether a move of length ``step`` from a node of clearance ``c`` may reach the surface (a mesh query)."""
    return step >= c


@wp.func
def pad_response(mesh: wp.uint64, xi: wp.vec3, vi: wp.vec3, c: float, up: wp.vec3, pad_height: float,
                 max_dist: float, feature_eps: float, winding_accuracy: float, sign_mode: int, rounds: int,
                 pad_tolerance: float):
    """(the velocity that brings xi + vi into the envelope and below the pad, the new clearance); see
    ``respond_to_boundary``."""
    p, step = free_move(xi, vi, up, pad_height)
    clearance = c - step
    if needs_mesh(step, c):
        for _r in range(rounds):
            q = closest_signed(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
            cp = wp.vec3(q[0], q[1], q[2])
            if q[3] > 0.0:
                p = cp
                clearance = 0.0
            elif q[3] < 0.0:
                clearance = wp.length(cp - p)
            else:
                clearance = 0.0
            if wp.dot(p, up) <= pad_height + pad_tolerance:
                break
            p = clamp_below(p, up, pad_height)
    return p - xi, clearance


@wp.func
def contract_response(mesh: wp.uint64, xi: wp.vec3, vi: wp.vec3, c: float, inset: float, max_dist: float,
                      feature_eps: float, winding_accuracy: float, sign_mode: int, rounds: int):
    """(the velocity that brings xi + vi at least ``inset`` inside the surface, the new clearance): the envelope
    contracted towards its interior (compression mode "contract").

    A point less than ``inset`` deep (or outside) moves to ``inset`` below its closest surface point, along the
    inward direction (the face's normal where it lies on the surface); repeated up to ``rounds`` times, where
    another part of the surface is then nearer (corners, thin parts). A last query keeps it inside the envelope
    itself (on the surface, where a part thinner than twice the inset leaves no room)."""
    p = xi + vi
    step = wp.length(vi)
    clearance = c - step
    if needs_mesh(step + inset, c):
        for _r in range(rounds):
            cp, side, normal = closest_signed_normal(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
            depth = wp.length(p - cp)
            if side < 0.0 and depth >= inset:
                break
            inward = -normal
            if depth > 1.0e-4 * inset:
                inward = wp.where(side < 0.0, 1.0, -1.0) * (p - cp) / depth
            p = cp + inset * inward
        q = closest_signed(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
        cp = wp.vec3(q[0], q[1], q[2])
        clearance = 0.0
        if q[3] > 0.0:
            p = cp
        elif q[3] < 0.0:
            clearance = wp.length(cp - p)
    return p - xi, clearance


@wp.func
def boundary_response(mesh: wp.uint64, xi: wp.vec3, vi: wp.vec3, c: float, up: wp.vec3, pad_height: float,
                      max_dist: float, feature_eps: float, winding_accuracy: float, sign_mode: int, rounds: int,
                      pad_tolerance: float, inset: float):
    """``pad_response``, or ``contract_response`` where ``inset`` > 0 (the pad then stays at the top)."""
    if inset > 0.0:
        return contract_response(mesh, xi, vi, c, inset, max_dist, feature_eps, winding_accuracy, sign_mode, rounds)
    return pad_response(mesh, xi, vi, c, up, pad_height, max_dist, feature_eps, winding_accuracy, sign_mode, rounds,
                        pad_tolerance)


@wp.kernel
def classify_inside(
    mesh: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    max_dist: float,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    inside: wp.array(dtype=wp.int32),
):
    """inside[i] = 1 where points[i] is strictly inside the mesh, else 0."""
    i = wp.tid()
    q = closest_signed(mesh, points[i], max_dist, feature_eps, winding_accuracy, sign_mode)
    r = int(0)
    if q[3] < 0.0:
        r = 1
    inside[i] = r


@wp.kernel
def signed_distance(
    mesh: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    max_dist: float,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    distance: wp.array(dtype=wp.float32),
):
    """distance[i] = the distance from points[i] to the surface, positive outside, negative inside (``max_dist``
    where no face is within it)."""
    i = wp.tid()
    p = points[i]
    q = closest_signed(mesh, p, max_dist, feature_eps, winding_accuracy, sign_mode)
    d = max_dist
    if q[3] != 0.0:
        d = q[3] * wp.length(wp.vec3(q[0], q[1], q[2]) - p)
    distance[i] = d


@wp.kernel
def respond_to_boundary(
    meshes: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    start: wp.array(dtype=wp.int32),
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
    """Bring p = x + v into world w's envelope and below its pad plane (up . p <= pad height), or, with an inset
    > 0, at least the inset inside the surface (``contract_response``).

    The feasible set is the mesh's volume cut by the pad's half-space; the response is found by
    alternating projections (pad, then mesh), at most ``rounds`` times, until the point is within
    the world's ``pad_tolerance`` of the pad's side; the last projection is always the mesh's, so the node is
    never left outside the envelope. The response is added to ``v`` (perfectly inelastic stop).
    ``clearance`` is updated to a lower bound of the new position's distance to the mesh surface
    (0 where it was projected onto it).
    """
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    vn, c = boundary_response(meshes[w], x[i], v[i], clearance[i], up, wf[w, WF_PAD], max_dist[w], feature_eps,
                              winding_accuracy, sign_mode, rounds, pad_tolerance[w], wf[w, WF_INSET])
    v[i] = vn
    clearance[i] = c


@wp.kernel
def respond_or_queue(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    up: wp.vec3,
    queue: wp.array(dtype=wp.int32),
    queued: wp.array(dtype=wp.int32),
):
    """The first of the two passes of the queued boundary response (``respond_to_queued`` is the second).

    A node whose move is shorter than its clearance gets the response ``respond_to_boundary`` gives it
    without a query (the pad's clamp only). The slot of every other node of an active world goes to ``queue``,
    counted at ``queued[0]`` (seeded 0). On a GPU the mesh queries then run in as few warps as there are
    queued nodes / 32, not in every warp that holds one of them (40 % of the warps at 1e5 nodes, 10 %
    of the nodes queried).
    """
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    xi = x[i]
    p, step = free_move(xi, v[i], up, wf[w, WF_PAD])
    c = clearance[i]
    if needs_mesh(step + wf[w, WF_INSET], c):
        queue[wp.atomic_add(queued, 0, 1)] = i
    else:
        v[i] = p - xi
        clearance[i] = c - step


@wp.kernel
def respond_to_queued(
    meshes: wp.array(dtype=wp.uint64),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    start: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    max_dist: wp.array(dtype=wp.float32),
    pad_tolerance: wp.array(dtype=wp.float32),
    up: wp.vec3,
    feature_eps: float,
    winding_accuracy: float,
    sign_mode: int,
    rounds: int,
    queue: wp.array(dtype=wp.int32),
    queued: wp.array(dtype=wp.int32),
):
    """``respond_to_boundary`` for the nodes ``respond_or_queue`` queued (launched over N threads,
    those past the count return at once): the same response, bit for bit."""
    k = wp.tid()
    if k >= queued[0]:
        return
    i = queue[k]
    w = world_of(start, i)
    vn, c = boundary_response(meshes[w], x[i], v[i], clearance[i], up, wf[w, WF_PAD], max_dist[w], feature_eps,
                              winding_accuracy, sign_mode, rounds, pad_tolerance[w], wf[w, WF_INSET])
    v[i] = vn
    clearance[i] = c
