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


QUANTILE = wp.constant(wp.float64(0.99))
"""The void's percentile (99) as numpy's ``percentile`` divides it."""
FL_TOP, FL_COVERAGE_RADIUS, FL_COVERAGE_MIN, FL_VOID_MAX, FL_TOP_GAP_MAX = (wp.constant(k) for k in range(5))
FL_COLUMNS = 5
"""The columns of a probed world's limits: its envelope's top z, and ``[fill]``'s coverage_radius, coverage_min,
void_max and top_gap_max."""
FILLS, FAILS, ASK_HOST = wp.constant(1), wp.constant(0), wp.constant(-1)


@wp.kernel
def probe_verdicts(
    d: wp.array(dtype=wp.float64),
    asked: wp.array2d(dtype=wp.int32),
    sr: wp.array2d(dtype=wp.float64),
    surface: wp.array(dtype=wp.int32),
    interior: wp.array(dtype=wp.int32),
    limits: wp.array2d(dtype=wp.float64),
    top: wp.array(dtype=wp.float32),
    verdict: wp.array(dtype=wp.int32),
):
    """verdict[k] for the k-th probed world w = asked[k, 0], whose distances are d[asked[k, 1]:], its surface[w]
    surface points' then its interior[w] interior points' (past R = sr[k, 1]: none within it; s = sr[k, 0]; its
    highest node top[k]): FILLS where its coverage, void and top gap pass ``limits[w]`` (FL_* columns), FAILS where
    one does not, ASK_HOST where the void cannot be told from distances within the radius.

    The host's measures (``analysis/fill.py fill_verdict`` of ``fill_measurements``' coverage, void and top gap;
    their NumPy reference from distances: ``tests/fill_reference.py probe_measures``), replayed: coverage is the
    share of surface distances within coverage_radius s; the void numpy's linear 99th percentile of the interior
    distances, from the counts against T = void_max s (and R) and, where its two order statistics straddle T, the
    two themselves; the top gap (envelope top - highest node) / s. Where both order statistics lie on one side of
    T the void is taken to pass or fail with them: it differs from the host's only where void / s rounds across
    void_max (a tie)."""
    k = wp.tid()
    w = asked[k, 0]
    a0 = asked[k, 1]
    sk = sr[k, 0]
    r = sr[k, 1]
    ns = surface[w]
    ni = interior[w]
    cover = limits[w, FL_COVERAGE_RADIUS] * sk
    covered = int(0)
    for i in range(ns):
        if d[a0 + i] <= cover:
            covered += 1
    ok = True
    if ns > 0:
        if wp.float64(covered) / wp.float64(ns) < limits[w, FL_COVERAGE_MIN]:
            ok = False
    if (limits[w, FL_TOP] - wp.float64(top[k])) / sk > limits[w, FL_TOP_GAP_MAX]:
        ok = False
    if ni == 0:
        verdict[k] = wp.where(ok, FILLS, FAILS)
        return
    t = limits[w, FL_VOID_MAX] * sk
    below = int(0)  # distances <= T
    within = int(0)  # distances <= R
    a = wp.float64(-1.0)  # the largest distance <= T
    b = wp.float64(INF)  # the smallest distance > T within R
    for i in range(ni):
        x = d[a0 + ns + i]
        if x <= r:
            within += 1
            if x <= t:
                below += 1
                a = wp.max(a, x)
            else:
                b = wp.min(b, x)
    n = wp.float64(ni)
    virtual = (n * QUANTILE + (wp.float64(1.0) - QUANTILE)) - wp.float64(1.0)
    p = int(wp.floor(virtual))
    q = p + 1
    gamma = virtual - wp.float64(p)
    if virtual >= n - wp.float64(1.0):  # (numpy's bounds: the last order statistic, or the first)
        p = ni - 1
        q = ni - 1
    elif virtual < wp.float64(0.0):
        p = 0
        q = 0
    if within <= q:  # the upper order statistic past R: the host's void is not finite
        low = int(wp.floor(QUANTILE * wp.float64(ni - 1)))
        if below >= low + 1 or r < t:
            verdict[k] = ASK_HOST
            return
        ok = False
    elif below <= p:
        ok = False
    elif below == p + 1 and q == p + 1:
        diff = b - a
        void = a + diff * gamma
        if gamma >= wp.float64(0.5):
            void = b - diff * (wp.float64(1.0) - gamma)
        if void / sk > limits[w, FL_VOID_MAX]:
            ok = False
    verdict[k] = wp.where(ok, FILLS, FAILS)
