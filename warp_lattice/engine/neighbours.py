"""The Verlet candidate lists of 1..B worlds: when a world's list still holds every pair within its threshold, its
rebuild over one cell grid of all worlds (each its own cells), and the slot reorder that comes with a rebuild of all.

The list of a world holds every pair within D_build + skin of the temporary positions it was built on. While
2 x (the largest drift of a temporary position since the build) plus the growth of D stays under the skin, every
pair within D is in it. The drift of an iteration is measured by the predict kernel but read back only with the
iteration's statistics, so the bound used is the last measured drift plus the most one iteration can add,
(1 + damping) s_k + damping s_(k-1) (s: the largest move of an iteration): no extra synchronisation, and still exact.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_lattice.engine.iteration import SlotSorter, list_covers, slot_grid_dims
from warp_lattice.engine.state import LatticeState
from warp_lattice.kernels import grid, reorder, springs


class CellGrid:
    """The cell grid of the candidate search (``kernels/grid.py``) over B worlds of N slots in all: each world's cells
    over its own box (``bounds``, (B, 6): lowest and highest corner) at its own width (``widths``, (B,)), all widths
    widened alike until the cells number at most 4N + 64.

    Attributes: widths (float64 (B,)), dims (int64 (B, 3) cells per axis); geom (float32 (B, 4): a world's lowest
    corner, 1 / its width) and cell_dims (int32 (B, 4): its cells per axis, the key of its first cell) on the device;
    keys and order (int32 (2N,): the sort's keys and the slots in key order), cell_start and cell_end (int32
    (at least the cells): each cell's range of the sorted slots).
    """

    def __init__(self, n: int, bounds: np.ndarray, widths: np.ndarray, device):
        self.bounds = np.asarray(bounds, dtype=np.float64).reshape(-1, 6)
        self.n, self.device = n, device
        self.keys = wp.zeros(2 * n, dtype=wp.int32, device=device)  # radix_sort_pairs needs twice the length
        self.order = wp.zeros(2 * n, dtype=wp.int32, device=device)
        self.geom = self.cell_dims = self.cell_start = self.cell_end = None
        self.layout(widths)

    def layout(self, widths: np.ndarray) -> None:
        """The cells at these widths (B,), in the arrays there are (the cell ranges grow where there are more cells;
        a grid built before must be built again)."""
        bounds, device = self.bounds, self.device
        widths = np.asarray(widths, dtype=np.float64)
        if not (np.isfinite(bounds).all() and np.isfinite(widths).all() and (widths > 0).all()):
            raise ValueError(f"a cell grid needs finite boxes and positive widths (widths {widths.tolist()})")
        lo, extent = bounds[:, :3], np.maximum(bounds[:, 3:] - bounds[:, :3], 0.0)
        budget = 4 * self.n + 64  # (counted in float64: an int64 product of huge dims could wrap)
        while np.maximum(np.ceil(extent / widths[:, None]), 1.0).prod(axis=1).sum() > budget:
            widths = widths * 1.25
        dims = np.maximum(np.ceil(extent / widths[:, None]), 1.0).astype(np.int64)
        self.widths, self.dims = widths, dims
        cells = dims.prod(axis=1)
        first = np.concatenate([[0], np.cumsum(cells)[:-1]])
        geom = np.column_stack([lo, 1.0 / widths]).astype(np.float32)
        cell_dims = np.column_stack([dims, first]).astype(np.int32)
        if self.geom is None:
            self.geom = wp.array(geom, dtype=wp.float32, device=device)
            self.cell_dims = wp.array(cell_dims, dtype=wp.int32, device=device)
        else:
            self.geom.assign(geom)
            self.cell_dims.assign(cell_dims)
        total = int(cells.sum())
        if self.cell_start is None or self.cell_start.shape[0] < total:
            self.cell_start = wp.zeros(total, dtype=wp.int32, device=device)
            self.cell_end = wp.zeros(total, dtype=wp.int32, device=device)

    def build(self, t: wp.array, start: wp.array) -> None:
        """Sort the slots of ``t`` (world w in ``start[w]:start[w + 1]``) by cell and mark each cell's range: launches,
        one radix sort and two memsets (no synchronisation; a conditional graph branch holds them)."""
        d, n = self.device, self.n
        wp.launch(grid.slot_cells, n, inputs=[t, start, self.geom, self.cell_dims], outputs=[self.keys, self.order],
                  device=d)
        wp.utils.radix_sort_pairs(self.keys, self.order, n)
        self.cell_start.zero_()
        self.cell_end.zero_()
        wp.launch(grid.cell_ranges, n, inputs=[self.keys, n, self.cell_start, self.cell_end], device=d)


class CandidateLists:
    """The candidate lists of the worlds of one :class:`~warp_lattice.engine.state.LatticeState` (world w in slots
    ``start[w]:start[w + 1]``), and what decides their rebuilds. ``origin`` and ``extent``: the box over all worlds
    (the slot sort's); ``c_D``, ``spacing`` (B,) and ``bounds`` (B, 6): each world's cells of the search.

    Attributes (per world, (B,) host arrays):
        valid: bool, the list may be used (False before the first build and after a kick).
        threshold: float64, D the list was built at, scene units.
        skin: float64, the skin it was built with, scene units.
        drift: float64, the largest drift of a temporary position since its build, last measured.
        speeds: (the largest move of the last iteration, of the one before), float64 each.
        rebuilt: bool, rebuilt in the current iteration.
        builds, reorders: how many rebuilds (of any world) and slot reorders there were.
    """

    def __init__(self, state: LatticeState, start_dev: wp.array, spacing: np.ndarray, origin: np.ndarray,
                 extent: np.ndarray, verlet_skin: float, reorder_every: int, c_D: np.ndarray, bounds: np.ndarray):
        b = len(spacing)
        self.state, self.start_dev, self.b = state, start_dev, b
        self.spacing, self.origin, self.extent = spacing, origin, extent
        self.verlet_skin, self.reorder_every = float(verlet_skin), int(reorder_every)
        d = self.device = state.device
        self.grid = CellGrid(state.n, bounds, (1.0 + self.verlet_skin) * np.maximum(c_D, 0.5) * spacing, d)
        """The cell grid of the candidate search (each world's width its search radius at l0 = its spacing, fixed
        for the run: the candidates' set does not depend on it, only their order)."""
        pinned = d.is_cuda
        self._radius_host = wp.zeros(b, dtype=wp.float32, device="cpu", pinned=pinned)
        self.radius = wp.zeros(b, dtype=wp.float32, device=d)
        """float32 (B,): each world's search radius D (1 + skin) of its last build."""
        self._sort_host = wp.zeros(1, dtype=wp.float32, device="cpu", pinned=pinned)
        self.sort_inv_cell = wp.zeros(1, dtype=wp.float32, device=d)
        """float32 (1,): 1 / the cell width of the last slot sort."""
        self._dims_host = wp.zeros(3, dtype=wp.int32, device="cpu", pinned=pinned)
        self.sort_dims = wp.zeros(3, dtype=wp.int32, device=d)
        """int32 (3,): the cells per axis of the last slot sort."""
        self._rebuild_host = wp.zeros(b, dtype=wp.int32, device="cpu", pinned=pinned)
        self.rebuild = wp.zeros(b, dtype=wp.int32, device=d)
        """int32 (B,): the worlds the last build searched (1)."""
        self.valid = np.zeros(b, dtype=bool)
        self.threshold = np.zeros(b)
        self.skin = np.zeros(b)
        self.drift = np.zeros(b)
        self.speeds = (np.zeros(b), np.zeros(b))
        self.rebuilt = np.zeros(b, dtype=bool)
        self.builds = 0
        self.reorders = 0
        self._sorter: SlotSorter | None = None

    def cell(self, threshold: np.ndarray) -> np.ndarray:
        """Per world, what the skin is a fraction of at ``threshold``: never below half the node spacing (l0 starts at
        0)."""
        return np.maximum(threshold, 0.5 * self.spacing)

    def covers(self, threshold: np.ndarray, damping: np.ndarray) -> np.ndarray:
        """bool (B,): whether each world's list holds every pair within ``threshold`` this iteration."""
        s_last, s_prev = self.speeds
        return list_covers(self.valid, self.drift, s_last, s_prev, damping, threshold, self.threshold, self.skin)

    def covers_one(self, threshold: float, damping: float) -> bool:
        """:meth:`ensure`'s test for world 0 of a batch of one, in scalars (the same float64 operations)."""
        s_last, s_prev = self.speeds
        return bool(list_covers(bool(self.valid[0]), float(self.drift[0]), float(s_last[0]), float(s_prev[0]),
                                damping, threshold, float(self.threshold[0]), float(self.skin[0])))

    def ensure(self, threshold: np.ndarray, damping: np.ndarray, active: np.ndarray) -> None:
        """Rebuild the lists of the ``active`` worlds where a pair within ``threshold`` might be missing.

        The cell grid (all worlds) is rebuilt whenever some world rebuilds; only those worlds' candidates
        are searched. A reorder moves every slot, so it comes with a rebuild of all.
        """
        need = active & ~self.covers(threshold, damping)
        if not need.any():
            return
        s = self.state
        skin = self.verlet_skin * self.cell(threshold)
        radius = threshold + skin
        if self.reorder_every and need.sum() == active.sum() and self.builds % self.reorder_every == 0:
            self.reorder(float(self.cell(radius)[active].max()))
        self._radius_host.numpy()[:] = radius
        wp.copy(self.radius, self._radius_host)
        self._mark(need)
        self.build_grid()
        while True:
            if s.candidate_slots == 0:
                s.grow_candidates(32)
            self.search()
            needed = int(s.candidate_overflow.numpy()[0])
            if needed == 0:
                break
            s.grow_candidates(int(needed * 1.25) + 4)  # a new list: every active world builds again
            need = active.copy()
            self._mark(need)
        self.rebuilt = need
        self.valid[need] = True
        self.threshold[need] = threshold[need]
        self.skin[need] = skin[need]
        self.drift[need] = 0.0
        self.builds += 1

    def build_grid(self) -> None:
        """The cell grid of every slot's temporary position (:meth:`CellGrid.build`)."""
        self.grid.build(self.state.t, self.start_dev)

    def search(self) -> None:
        """The candidates of the worlds marked in ``rebuild`` within their ``radius``, from the grid (the count of the
        longest list into ``candidate_overflow`` where it outgrows the buffer; no synchronisation)."""
        s, g = self.state, self.grid
        s.candidate_overflow.zero_()
        wp.launch(springs.build_candidates, s.n,
                  inputs=[g.geom, g.cell_dims, g.cell_start, g.cell_end, g.order, s.t, self.start_dev,
                          self.rebuild, s.t_build, self.radius, s.candidates, s.candidate_count,
                          s.candidate_overflow], device=self.device)

    def _mark(self, need: np.ndarray) -> None:
        self._rebuild_host.numpy()[:] = need
        wp.copy(self.rebuild, self._rebuild_host)

    def measured(self, speed: np.ndarray, drift: np.ndarray) -> None:
        """An iteration's largest move and drift (float64 (B,)) of every world; a world rebuilt in it starts at 0
        (its drift was measured against the old build)."""
        self.drift = drift
        self.drift[self.rebuilt] = 0.0
        self.speeds = (speed, self.speeds[0])

    def measured_one(self, speed: float, drift: float) -> None:
        """:meth:`measured` for a batch of one, in scalars."""
        s_last, s_prev = self.speeds
        self.drift[0] = 0.0 if self.rebuilt[0] else drift
        s_prev[0] = speed  # the arrays swap roles: (this speed, the last one)
        self.speeds = (s_prev, s_last)

    def invalidate(self, worlds=slice(None)) -> None:
        """These worlds (default: all) rebuild their lists at the next iteration (after a kick: moves are
        unbounded)."""
        self.valid[worlds] = False

    @property
    def sorter(self) -> SlotSorter:
        """The slot sort's scratch arrays (made at the first use)."""
        self._sorter = self._sorter or SlotSorter(self.state)
        return self._sorter

    def sort_slots(self) -> None:
        """Sort the slots of each world by the cell of its temporary position in the grid of ``sort_inv_cell`` and
        ``sort_dims`` (world-major keys: each world keeps its slot range; no synchronisation, no count)."""
        s = self.state
        self.sorter.sort(reorder.cell_keys, [s.t, self.start_dev, wp.vec3(*self.origin), self.sort_inv_cell,
                                             self.sort_dims])

    def reorder(self, cell: float) -> None:
        """Sort the slots of each world by their cell at width ``cell`` (:meth:`sort_slots`), counted.

        Neighbours then sit together in memory, so the spring pass reads them coalesced. Each slot's node is kept
        in ``state.ids``; every host view is in node order. (Which slot of a pair is the lower decides which end
        runs its strut test: the width is the largest search radius, as the resident loop computes it too.)
        """
        self._sort_host.numpy()[0] = 1.0 / cell
        self._dims_host.numpy()[:] = slot_grid_dims(self.extent, cell, self.b)
        wp.copy(self.sort_inv_cell, self._sort_host)
        wp.copy(self.sort_dims, self._dims_host)
        self.sort_slots()
        self.reorders += 1
