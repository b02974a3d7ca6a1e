"""The cell grid of the candidate search: every slot's cell (each world has its own cells, over its own box at its own
width: ``geom`` float32 (B, 4) holds a world's lowest corner and 1 / its cell width, ``dims`` int32 (B, 4) its cells
per axis and the key of its first cell), the slots sorted by key, and each cell's range of the sorted slots; a query
visits the cells a ball overlaps.

Made of launches, one radix sort and memsets, all of which a conditional branch of a captured graph holds (a
``wp.HashGrid`` build copies its descriptor from host memory, which such a branch cannot). Cells are clamped to the
grid, so a node outside the box sits in a border cell, which every query reaching the border visits.
"""

import warp as wp

from .reorder import cell_index, cell_of
from .rows import world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

REACH_SLACK = wp.constant(1.0e-5)
"""Relative widening of a query's ball for the cells it visits (never for the distance test): a pair at the radius
stays found where float32 rounding puts the ball's edge across a cell boundary."""


@wp.func
def world_cells(geom: wp.array2d(dtype=wp.float32), w: int):
    """(world w's lowest corner, 1 / its cell width)."""
    return wp.vec3(geom[w, 0], geom[w, 1], geom[w, 2]), geom[w, 3]


@wp.kernel
def slot_cells(
    t: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    geom: wp.array2d(dtype=wp.float32),
    dims: wp.array2d(dtype=wp.int32),
    keys: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
):
    """keys[i]: the cell of slot i's temporary position among its world's cells; order[i] = i (sorted with the
    keys)."""
    i = wp.tid()
    w = world_of(start, i)
    origin, inv_cell = world_cells(geom, w)
    keys[i] = dims[w, 3] + cell_index(t[i], origin, inv_cell, dims[w, 0], dims[w, 1], dims[w, 2])
    order[i] = i


@wp.kernel
def cell_ranges(keys: wp.array(dtype=wp.int32), n: int, cell_start: wp.array(dtype=wp.int32),
                cell_end: wp.array(dtype=wp.int32)):
    """From the sorted keys: cell c holds the sorted slots cell_start[c]:cell_end[c] (both 0 for an empty cell:
    zeroed before)."""
    k = wp.tid()
    key = keys[k]
    if k == 0 or keys[k - 1] != key:
        cell_start[key] = k
    if k == n - 1 or keys[k + 1] != key:
        cell_end[key] = k + 1


@wp.func
def ball_cells(p: wp.vec3, reach: float, geom: wp.array2d(dtype=wp.float32), dims: wp.array2d(dtype=wp.int32),
               w: int):
    """(lowest, highest) cell per axis of world w that the ball of radius ``reach`` around p overlaps, clamped to
    its grid."""
    origin, inv_cell = world_cells(geom, w)
    a = (p - wp.vec3(reach, reach, reach) - origin) * inv_cell
    b = (p + wp.vec3(reach, reach, reach) - origin) * inv_cell
    lo = wp.vec3i(cell_of(a[0], dims[w, 0]), cell_of(a[1], dims[w, 1]), cell_of(a[2], dims[w, 2]))
    hi = wp.vec3i(cell_of(b[0], dims[w, 0]), cell_of(b[1], dims[w, 1]), cell_of(b[2], dims[w, 2]))
    return lo, hi


@wp.func
def collect_in_cells(
    t: wp.array(dtype=wp.vec3),
    i: int,
    w: int,
    radius: float,
    geom: wp.array2d(dtype=wp.float32),
    dims: wp.array2d(dtype=wp.int32),
    cell_start: wp.array(dtype=wp.int32),
    cell_end: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    candidates: wp.array2d(dtype=wp.int32),
):
    """Every j != i of world w within ``radius`` (>= 0) of t[i] into column i of ``candidates`` (as far as its S rows
    go); returns the true count, also past S."""
    p = t[i]
    r2 = radius * radius
    lo, hi = ball_cells(p, radius * (1.0 + REACH_SLACK), geom, dims, w)
    dim_x, dim_y = dims[w, 0], dims[w, 1]
    base = dims[w, 3]
    slots = candidates.shape[0]
    c = int(0)
    for cz in range(lo[2], hi[2] + 1):
        for cy in range(lo[1], hi[1] + 1):
            row = base + (cz * dim_y + cy) * dim_x
            for cx in range(lo[0], hi[0] + 1):
                key = row + cx
                for k in range(cell_start[key], cell_end[key]):
                    j = order[k]
                    if j != i:
                        d = t[j] - p
                        if wp.dot(d, d) <= r2:
                            if c < slots:
                                candidates[c, i] = j
                            c += 1
    return c
