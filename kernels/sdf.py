"""Signed distance of a solid lattice: struts as capsules, nodes as balls, optionally clipped to the envelope and
joined to a skin on it (negative inside). The field is exact within ``cap`` of the surface and ``cap`` beyond it,
so it stays 1-Lipschitz (what the sparse marching cubes' octree needs to prune cells)."""

import warp as wp

from .boundary import SIGN_WINDING, closest_signed

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.func
def capsule_distance(p: wp.vec3, a: wp.vec3, b: wp.vec3, r: float):
    ab = b - a
    t = wp.clamp(wp.dot(p - a, ab) / wp.max(wp.dot(ab, ab), 1.0e-30), 0.0, 1.0)
    return wp.length(p - (a + t * ab)) - r


@wp.func
def envelope_distance(mesh: wp.uint64, p: wp.vec3, reach: float):
    q = closest_signed(mesh, p, reach, 1.0e-3, 2.0, SIGN_WINDING)
    d = reach
    if q[3] != 0.0:
        d = q[3] * wp.length(wp.vec3(q[0], q[1], q[2]) - p)
    return d


@wp.kernel
def lattice_sdf(
    points: wp.array(dtype=wp.vec3),
    segment_grid: wp.uint64,
    seg_a: wp.array(dtype=wp.vec3),
    seg_b: wp.array(dtype=wp.vec3),
    segment_query: float,
    strut_radius: float,
    node_grid: wp.uint64,
    nodes: wp.array(dtype=wp.vec3),
    node_query: float,
    node_radius: float,
    cap: float,
    envelope: wp.uint64,
    reach: float,
    clip: int,
    shell: float,
    out: wp.array(dtype=wp.float32),
):
    """out[i] = the solid's signed distance at points[i]: min over the capsules of the segments (hashed by their
    midpoints, each at most ``segment_query - cap - strut_radius`` long from midpoint to end) and the balls of the
    nodes, capped at ``cap``; then, with ``clip``, at least the envelope's distance, and with ``shell > 0`` at most
    the distance of the skin (the part of the envelope within ``shell`` of its surface)."""
    i = wp.tid()
    p = points[i]
    d = cap
    query = wp.hash_grid_query(segment_grid, p, segment_query)
    k = int(0)
    while wp.hash_grid_query_next(query, k):
        d = wp.min(d, capsule_distance(p, seg_a[k], seg_b[k], strut_radius))
    if node_radius > 0.0:
        query_n = wp.hash_grid_query(node_grid, p, node_query)
        m = int(0)
        while wp.hash_grid_query_next(query_n, m):
            d = wp.min(d, wp.length(p - nodes[m]) - node_radius)
    if clip != 0 or shell > 0.0:
        e = envelope_distance(envelope, p, reach)
        if clip != 0:
            d = wp.max(d, e)
        if shell > 0.0:
            d = wp.min(d, wp.max(e, -shell - e))
    out[i] = d


@wp.kernel
def envelope_inset(points: wp.array(dtype=wp.vec3), envelope: wp.uint64, reach: float, thickness: float,
                   out: wp.array(dtype=wp.float32)):
    """out[i] = the envelope's signed distance at points[i] plus ``thickness``: negative only deeper inside."""
    i = wp.tid()
    out[i] = envelope_distance(envelope, points[i], reach) + thickness
