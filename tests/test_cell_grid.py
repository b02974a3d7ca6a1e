"""The cell grid of the candidate search (kernels/grid.py, engine/neighbours.CellGrid): every pair of a world within
its radius, and only those, against a brute-force NumPy reference, for several worlds sharing one box, nodes outside
the box, radii across cell boundaries and grids widened by their cell budget."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import springs

from warp_lattice.engine.neighbours import CellGrid


def candidates(points, sizes, radii, width, device, box=(0.0, 10.0), slots=64, grid=None):
    n = len(points)
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)
    lo, hi = box
    widths = np.broadcast_to(np.asarray(width, dtype=np.float64), (len(sizes),))
    if grid is None:
        g = CellGrid(n, np.tile([lo, lo, lo, hi, hi, hi], (len(sizes), 1)), widths, device)
    else:
        g = grid
        g.layout(widths)
    t = wp.array(points.astype(np.float32), dtype=wp.vec3, device=device)
    start_dev = wp.array(start, dtype=wp.int32, device=device)
    g.build(t, start_dev)
    cand = wp.zeros((slots, n), dtype=wp.int32, device=device)
    count = wp.zeros(n, dtype=wp.int32, device=device)
    overflow = wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(springs.build_candidates, n,
              inputs=[g.geom, g.cell_dims, g.cell_start, g.cell_end, g.order, t, start_dev,
                      wp.ones(len(sizes), dtype=wp.int32, device=device), wp.zeros_like(t),
                      wp.array(np.asarray(radii, np.float32), dtype=wp.float32, device=device), cand, count, overflow],
              device=device)
    c, k = cand.numpy(), count.numpy()
    assert overflow.numpy()[0] == 0
    return {(i, int(j)) for i in range(n) for j in c[:k[i], i]}, g


def reference(points, sizes, radii):
    p = points.astype(np.float32)
    out, s = set(), 0
    for size, r in zip(sizes, radii, strict=True):
        q = p[s:s + size]
        d2 = ((q[:, None] - q[None]) ** 2).sum(-1)
        i, j = np.nonzero(d2 <= np.float32(r) ** 2)
        out |= {(s + int(a), s + int(b)) for a, b in zip(i, j, strict=True) if a != b}
        s += size
    return out


@pytest.mark.parametrize("width", [0.3, 1.0, 2.5, 40.0])
def test_the_grid_finds_every_pair_of_each_world_within_its_radius(device, width):
    rng = np.random.default_rng(5)
    sizes = [120, 1, 200, 60]
    points = rng.random((sum(sizes), 3)) * 10.0
    points[::17] += rng.normal(0.0, 3.0, (len(points[::17]), 3))  # some outside the box: border cells
    radii = [0.9, 0.5, 1.3, 2.2]
    got, _ = candidates(points, sizes, radii, width, device)
    assert got == reference(points, sizes, radii)


def test_a_grid_laid_out_again_at_other_widths_finds_the_same_pairs(device):
    """One grid laid out at finer, then coarser, then finer widths again (its cell ranges grown once, then kept
    larger than needed): the pairs of a grid made at each width."""
    rng = np.random.default_rng(8)
    sizes = [150, 90]
    points = rng.random((sum(sizes), 3)) * 10.0
    radii = [1.1, 0.7]
    _, g = candidates(points, sizes, radii, 2.5, device)
    for width in (0.8, 4.0, 0.5, 1.5):
        got, _ = candidates(points, sizes, radii, width, device, grid=g)
        want, fresh = candidates(points, sizes, radii, width, device)
        assert got == want == reference(points, sizes, radii)
        np.testing.assert_array_equal(g.dims, fresh.dims)
        assert g.cell_start.shape[0] >= int(fresh.dims.prod(axis=1).sum())


def test_pairs_at_the_radius_across_cell_boundaries_are_found(device):
    """Pairs exactly at the radius (as float32 computes it), straddling cell faces."""
    r, width = 0.75, 0.75
    a = np.array([[0.75 * k + 0.001 * k, 3.0, 3.0] for k in range(8)])
    b = a + np.array([r, 0.0, 0.0])
    points = np.concatenate([a, b])
    radii = [float(np.sqrt(((points[8:].astype(np.float32) - points[:8].astype(np.float32)) ** 2).sum(-1)).max())]
    got, _ = candidates(points, [16], radii, width, device)
    assert got == reference(points, [16], radii)


def test_worlds_of_their_own_widths_find_their_own_pairs(device):
    """Each world's cells at its own width (a batch of small and large spacings)."""
    rng = np.random.default_rng(8)
    sizes = [8, 300, 40]
    points = rng.random((sum(sizes), 3)) * 10.0
    radii = [4.0, 0.6, 1.8]
    got, g = candidates(points, sizes, radii, [5.0, 0.7, 2.0], device)
    assert got == reference(points, sizes, radii)
    assert g.dims[0].prod() < g.dims[2].prod() < g.dims[1].prod()


def test_a_grid_over_its_cell_budget_widens_its_cells():
    g = CellGrid(100, np.tile([0.0, 0.0, 0.0, 1000.0, 1000.0, 1000.0], (3, 1)), np.ones(3), "cpu")
    assert int(g.dims.prod(axis=1).sum()) <= 4 * 100 + 64 and (g.widths > 1.0).all()


def test_a_huge_box_or_a_bad_width_never_makes_a_grid_that_wraps():
    g = CellGrid(100, np.array([[0.0, 0.0, 0.0, 2.0**21, 2.0**21, 2.0**22]]), np.ones(1), "cpu")
    assert 0 < int(g.dims.prod()) <= 4 * 100 + 64
    for widths in ([0.0], [float("nan")], [-1.0]):
        with pytest.raises(ValueError):
            CellGrid(10, np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]]), np.array(widths), "cpu")


def test_nodes_past_the_int32_range_of_cells_stay_found(device):
    """A pair far outside the box (cell coordinates past 2^31) sits in the border cell, which its query visits."""
    rng = np.random.default_rng(2)
    filler = rng.random((600, 3)) * 10.0
    far = np.array([[2147483520.0, 1.0, 1.0], [2147483648.0, 1.0, 1.0]])
    points = np.concatenate([far, filler])
    got, _ = candidates(points, [2, 600], [300.0, 0.5], 1.0, device)
    assert got == reference(points, [2, 600], [300.0, 0.5]) and (0, 1) in got
