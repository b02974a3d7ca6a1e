"""The fill probe's distances on the device: for sample points of one world's envelope, the distance to the nearest
of its nodes within a radius (over the cell grid of ``kernels/grid.py`` built on the positions), and the highest node.

A point with no node within the radius gets +inf: the probe needs a distance exactly only where it is below the
coverage radius or could be the void's percentile, and it asks the host for the rest (``engine/fill_probe.py``).
Distances are float64, from the float32 positions as the host reads them, so they are the host's.
"""

import warp as wp

from .grid import REACH_SLACK, ball_cells

# no fused multiply-add: a distance is the host's to the last bit; no gradients are taken: no adjoint code
wp.set_module_options({"fuse_fp": False, "enable_backward": False})

INF = wp.constant(wp.float64(1.0e300))
"""A distance past the radius (the host reads anything above its radius as none found)."""


@wp.kernel
def nearest_node(
    points: wp.array(dtype=wp.vec3d),
    w: int,
    radius: wp.float64,
    x: wp.array(dtype=wp.vec3),
    geom: wp.array2d(dtype=wp.float32),
    dims: wp.array2d(dtype=wp.int32),
    cell_start: wp.array(dtype=wp.int32),
    cell_end: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.float64),
):
    """out[k]: the distance from points[k] to the nearest node of world w (slots in the grid's cells) within
    ``radius``, else INF. The cells visited cover the ball widened by the grid's slack and the float32 rounding of
    the point."""
    k = wp.tid()
    p = points[k]
    pf = wp.vec3(wp.float32(p[0]), wp.float32(p[1]), wp.float32(p[2]))
    rf = wp.float32(radius)
    reach = rf * (1.0 + REACH_SLACK) + 1.0e-6 * wp.max(wp.abs(pf[0]), wp.max(wp.abs(pf[1]), wp.abs(pf[2])))
    lo, hi = ball_cells(pf, reach, geom, dims, w)
    dim_x, dim_y = dims[w, 0], dims[w, 1]
    base = dims[w, 3]
    best = radius * radius
    found = int(0)
    for cz in range(lo[2], hi[2] + 1):
        for cy in range(lo[1], hi[1] + 1):
            row = base + (cz * dim_y + cy) * dim_x
            for cx in range(lo[0], hi[0] + 1):
                key = row + cx
                for s in range(cell_start[key], cell_end[key]):
                    q = x[order[s]]
                    dx = wp.float64(q[0]) - p[0]
                    dy = wp.float64(q[1]) - p[1]
                    dz = wp.float64(q[2]) - p[2]
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 <= best:
                        best = d2
                        found = 1
    if found == 1:
        out[k] = wp.sqrt(best)
    else:
        out[k] = INF


@wp.kernel
def highest_node(x: wp.array(dtype=wp.vec3), first: int, top: wp.array(dtype=wp.float32)):
    """top[0]: the largest z of the slots first + tid (set to -inf before; a maximum is the same in any order)."""
    wp.atomic_max(top, 0, x[first + wp.tid()][2])
