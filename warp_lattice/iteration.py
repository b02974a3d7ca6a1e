"""One iteration: host wrappers launching the kernels in order, nothing else.

    t = x + v -> hash grid on t -> springs (regrow and redo on overflow) -> forces into v
    -> boundary and pad response into v -> x += v, v *= damping -> valence range
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .devices import deterministic_records, more_deterministic_records, records_ran_out
from .envelope import Envelope
from .errors import CapacityError, EnvelopeError
from .kernels import boundary, forces, integrate, reduce, reorder, springs, struts
from .kernels import worlds as kworlds
from .state import (
    STAT_ABOVE,
    STAT_BELOW,
    STAT_COUNT,
    STAT_DEGREE_SUM,
    STAT_MAX_VALENCE,
    STAT_MIN_VALENCE,
    STAT_QUEUED,
    STAT_SPEED_BITS,
    STAT_SPRINGS,
    LatticeState,
    stats_seed,
)

FEATURE_EPS = 1e-3
"""Barycentric weight under which the closest point counts as near an edge or a vertex (the winding number decides
there); far above float32 noise."""
BOUNDARY_ROUNDS = 8
"""Alternating pad/mesh projections per node at most (1 unless the node is at the pad and a wall)."""


@dataclass(frozen=True)
class IterationStats:
    """What one iteration reports to the controller."""

    springs: int
    min_valence: int
    max_valence: int
    max_speed: float
    below: int = 0
    """Nodes with a valence below ``band[0]``."""
    above: int = 0
    """Nodes with a valence above ``band[1]``."""
    band: tuple[int, int] = (3, 12)


@dataclass(frozen=True)
class StepConstants:
    """Constants of the iteration, scene units."""

    c_D: float
    attraction_ratio: float
    damping: float
    min_mean_valence: float
    winding_accuracy: float
    spacing: float
    sign_mode: int = 0
    """0: face normal inside faces, winding number near edges and vertices (default); 1: winding number."""
    strut_tolerance: float = 0.02
    """A spring exists only where its segment stays inside the envelope up to this fraction of l0 (< 0: no test)."""

    @classmethod
    def of(cls, sim, spacing: float) -> StepConstants:
        """The constants of a run's :class:`~warp_lattice.params.SimulationParams` at node ``spacing``."""
        return cls(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy, spacing,
                   sim.sign_mode, sim.strut_tolerance if sim.struts_inside else -1.0)


CONCAVE_REACH = 1.6
"""The strut test's concave region is found for segments up to this many c_D spacings long (longer ones, as in
runs of a few nodes, are tested wherever they are near the surface)."""


def concave_reach(constants: StepConstants) -> float:
    """The longest segment, scene units, the concave region of the strut test is valid for."""
    return CONCAVE_REACH * constants.c_D * constants.spacing


def strut_test(constants: StepConstants, envelope: Envelope, device):
    """(the strut test's tolerance per unit of l0, the ``wp.Mesh`` of the envelope's concave region): (-1, None)
    where no segment between two points inside can leave (a convex envelope, or no concave region)."""
    if constants.strut_tolerance < 0:
        return -1.0, None
    concave = envelope.concave_mesh(device, concave_reach(constants))
    return (-1.0, None) if concave is None else (constants.strut_tolerance, concave)


def grid_dimensions(extent: np.ndarray, cell: float, n: int) -> tuple[int, int, int]:
    """Hash-grid cells per axis covering ``extent`` at ``cell`` width, at most ~4N + 64 cells in all.

    The grid wraps cells modulo its dimensions: fewer cells alias distant nodes into one
    bucket (more candidates, still exact after the distance test), so dimensions follow
    the envelope, capped so the grid's memory stays proportional to N.
    """
    dims = np.maximum(np.ceil(np.asarray(extent) / max(cell, 1e-30)).astype(np.int64) + 1, 1)
    budget = 4 * n + 64
    while int(np.prod(dims)) > budget:
        dims = np.maximum((dims * 0.8).astype(np.int64), 1)
    return int(dims[0]), int(dims[1]), int(dims[2])


def force_scale(envelope: Envelope) -> float:
    """Fixed-point units per scene unit of the gather passes' force sums: 2^50 / (the bounding-box diagonal
    rounded up to a power of two). Sums up to 2^13 diagonals fit an int64, at a resolution of 2^-50 diagonals."""
    lo, hi = envelope.bounds
    diagonal = max(float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))), 1e-30)
    return float(2.0 ** (50 - math.ceil(math.log2(diagonal))))


def list_covers(valid, drift, s_last, s_prev, damping, threshold, list_threshold, skin):
    """Whether a Verlet list (built with ``skin`` at ``list_threshold``, ``valid``) still holds every pair within
    ``threshold`` this iteration: the last measured ``drift`` plus the most one iteration can add,
    (1 + damping) s_last + damping s_prev, twice, plus the threshold's growth, within the skin.

    Floats or (B,) arrays alike (the same float64 operations in the same order either way).
    """
    bound = drift + (1.0 + damping) * s_last + damping * s_prev
    return valid & (2.0 * bound + (threshold - list_threshold) <= skin)


REDUCE_THREADS = 65536
"""Threads of the grid-stride valence reduction (at most N)."""

QUEUE_MIN_NODES = 250_000
"""Nodes from which a CUDA Stepper queues its boundary response by default. On one H100 (bench/step.py,
settled cube) the queue cost 12 % at 1e4 nodes, tied at 1e5 and saved 14 % at 1e6 and 7 % at 1e7."""


def queue_by_default(device, nodes: int) -> bool:
    """Whether a Stepper on ``device`` (a ``wp.Device``) with ``nodes`` nodes queues its boundary response when
    not told: on CUDA from :data:`QUEUE_MIN_NODES` nodes; never on the CPU, whose one thread per node gains
    nothing from packing the queries together."""
    return bool(device.is_cuda) and nodes >= QUEUE_MIN_NODES


class Stepper:
    """Owns the hash grid and the mesh of a run and advances a :class:`LatticeState`.

    Two force passes, the same springs and forces: ``gather`` (default) finds each node's springs
    and sums their forces in one pass, without atomics or the spring buffer (the buffer is filled
    on demand, by :meth:`springs_now`, for snapshots); ``scatter`` writes every spring to the
    buffer through an atomic counter and accumulates forces per spring with atomics (the
    thesis's formulation, literally). ``boundary_queue``: the boundary response in two passes, the nodes
    that need a mesh query first gathered into a queue (the same response bit for bit; fewer GPU
    warps run the queries); ``None`` chooses by :func:`queue_by_default`. Every kernel launch is recorded once
    (``record_cmd=True``) and replayed with only its scalars changed; the launches that read
    the spring buffer are recorded again when it grows.
    """

    def __init__(self, state: LatticeState, envelope: Envelope, constants: StepConstants, force_pass: str = "gather",
                 verlet_skin: float = 0.25, reorder_every: int = 0, valence_band: tuple[int, int] = (3, 12),
                 boundary_queue: bool | None = None):
        if force_pass not in FORCE_PASSES:
            raise ValueError(f"force_pass must be one of {FORCE_PASSES}")
        self.state = state
        self.const = constants
        self.force_pass = force_pass
        self.verlet_skin = verlet_skin
        self.reorder_every = reorder_every
        if boundary_queue is None:
            boundary_queue = queue_by_default(state.device, state.n)
        self._boundary_queue = bool(boundary_queue)
        self.valence_band = (int(valence_band[0]), int(valence_band[1]))
        self.reorders = 0
        self._sorter: SlotSorter | None = None
        self.list_builds = 0
        self._list_valid = False
        self._list_threshold = 0.0
        self._list_skin = 0.0
        self._drift = 0.0
        self._speeds = (0.0, 0.0)
        self.device = state.device
        self.mesh = envelope.warp_mesh(self.device)
        self.strut_ratio, self.concave = strut_test(constants, envelope, self.device)
        self.concave_max = concave_reach(constants)
        if self.concave is not None and state.candidate_slots and not state.needs_cut:
            state.needs_cut = True
            state.grow_candidates(state.candidate_slots)
        state.needs_cut = state.needs_cut or self.concave is not None
        lo, hi = envelope.bounds
        self.max_dist = float(4.0 * np.linalg.norm(hi - lo) + 1.0)
        self.grid = wp.HashGrid(*grid_dimensions(hi - lo, constants.spacing, state.n), device=self.device)
        self.origin, self.extent = lo, hi - lo
        self.up = wp.vec3(0.0, 0.0, 1.0)
        self.pad_tolerance = 1e-6 * float(np.linalg.norm(hi - lo))
        self.force_scale = wp.float64(force_scale(envelope))
        self._stats_init = wp.array(stats_seed(), dtype=wp.int32, device=self.device)
        self._rows: tuple[wp.array, wp.array] | None = None
        self._queue = wp.zeros(state.n, dtype=wp.int32, device=self.device) if self._boundary_queue else None
        pinned = self.device.is_cuda
        self._stats_host = wp.zeros(STAT_COUNT, dtype=wp.int32, device="cpu", pinned=pinned)
        self._stats_view = self._stats_host.numpy()
        self._motion_view = self._stats_view[STAT_SPEED_BITS:STAT_QUEUED].view(np.float32)  # (speed, drift)
        self.threshold = 0.0
        self._buffered = 0
        self.strut_tolerance = -1.0
        """The strut test's tolerance this iteration, scene units (strut_ratio l0; < 0: no test)."""
        self.last = IterationStats(0, 0, 0, 0.0)
        self._record()

    def _record(self) -> None:
        s, c, d = self.state, self.const, self.device
        self._records = deterministic_records()  # the record bound of deterministic mode these launches have

        def rec(kernel, dim, inputs):
            return wp.launch(kernel, dim, inputs=inputs, device=d, record_cmd=True)

        self._predict = rec(integrate.predict_positions, s.n, [s.x, s.v, s.t])
        self._predict_drift = rec(integrate.predict_positions_with_drift, s.n,
                                  [s.x, s.v, s.t_build, s.t, s.motion_partial])
        strut_args = [self.mesh.id, s.reach, s.concave_reach, s.speed, -1.0, self.concave_max, self.max_dist,
                      FEATURE_EPS, c.winding_accuracy, c.sign_mode]
        self._reach = None if self.concave is None else rec(struts.strut_reach, s.n, [
            self.concave.id, s.x, s.v, s.t, s.clearance, self.concave_max, s.reach, s.concave_reach, 0.0, s.speed])
        self._springs = rec(springs.build_springs, s.n, [self.grid.id, s.t, 0.0, 0.0, s.edges, s.stats, s.valence,
                                                         *strut_args])
        self._gather = rec(forces.gather_spring_forces, s.n, [self.grid.id, s.t, 0.0, 0.0, 0.0, 0.0, s.v, s.valence,
                                                            self.force_scale, *strut_args])
        self._forces = rec(forces.accumulate_spring_forces, 1, [s.t, s.edges, 0.0, 0.0, 0.0, 0.0, s.f])
        self._add_forces = rec(forces.add_forces_to_velocity, s.n, [s.f, s.v])
        mesh_args = [self.mesh.id, s.x, s.v, s.clearance, self.up, 0.0, self.max_dist, FEATURE_EPS,
                     c.winding_accuracy, c.sign_mode, BOUNDARY_ROUNDS, self.pad_tolerance]
        if self.boundary_queue:  # only the launches of the response in use are recorded
            self._free_or_queue = rec(boundary.respond_or_queue, s.n,
                                      [s.x, s.v, s.clearance, self.up, 0.0, self._queue, s.stats, STAT_QUEUED, 0.0])
            self._queued = rec(boundary.respond_to_queued, s.n, [*mesh_args, self._queue, s.stats, STAT_QUEUED, 0.0])
        else:
            self._boundary = rec(boundary.respond_to_boundary, s.n, [*mesh_args, 0.0])
        self._move = rec(integrate.move_and_damp, s.n, [s.x, s.v, c.damping, s.motion_partial])
        threads = min(s.n, REDUCE_THREADS)
        assert threads >= s.motion_partial.shape[0], "the valence reduction folds every motion slot: one thread each"
        self._valence_stats = rec(reduce.valence_stats, threads, [s.valence, s.n, threads, *self.valence_band, s.stats,
                                                                  s.motion_partial])
        self._build_list = rec(springs.build_candidates, s.n, [self.grid.id, s.t, 0.0, s.candidates,
                                                               s.candidate_count, s.candidate_overflow])
        cut = [int(self.concave is not None), s.cut]
        self._flags = None if self.concave is None else rec(struts.strut_flags, s.n, [
            self.mesh.id, s.t, s.candidates, s.candidate_count, 0.0, s.reach, s.concave_reach, s.speed, -1.0,
            self.concave_max, self.max_dist, FEATURE_EPS, c.winding_accuracy, c.sign_mode, s.cut])
        self._list_springs = rec(springs.springs_from_candidates, s.n,
                                 [s.t, s.candidates, s.candidate_count, 0.0, s.edges, s.stats, *cut])
        self._list_gather = rec(forces.gather_spring_forces_from_candidates, s.n,
                                [s.t, s.candidates, s.candidate_count, 0.0, 0.0, 0.0, 0.0, s.v, s.valence,
                                 self.force_scale, *cut])

    def predict(self, threshold: float = 0.0) -> None:
        if self._reach is not None:  # the strut test's bounds, from the last t (before it is overwritten)
            self._reach.set_param_by_name("threshold", threshold)
            self._reach.launch()
        (self._predict_drift if self.verlet else self._predict).launch()

    def build_grid(self, threshold: float) -> None:
        """Bucket the temporary positions for queries of radius ``threshold``."""
        self.threshold = threshold
        self.grid.build(self.state.t, self._cell(threshold))

    def _cell(self, radius: float) -> float:
        """Hash-grid cell width for queries of ``radius``: never below half the node spacing (l0 starts at 0)."""
        return max(radius, 0.5 * self.const.spacing)

    def rebuild_springs(self, threshold: float, l0: float = 0.0) -> int:
        """Springs between temporary positions within ``threshold`` (and the contacts nearer than ``l0``) into the
        buffer (grown on overflow); returns the entries written."""
        self.build_grid(threshold)
        self._springs.set_param_by_name("l0", l0)
        self._buffered = self._write_springs(from_list=False)
        return self._buffered

    def _write_springs(self, from_list: bool) -> int:
        s = self.state
        while True:
            wp.copy(s.stats, self._stats_init)
            launch = self._list_springs if from_list else self._springs
            launch.set_param_by_name("threshold", self.threshold)
            if not from_list:
                launch.set_param_by_name("strut_tolerance", self.strut_tolerance)
            try:
                launch.launch()
            except wp.WarpDeterminismError as err:  # deterministic mode: a node has more springs than records kept
                if not records_ran_out(err):
                    raise
                more_deterministic_records(s.n, self._records)
                self._record()  # launches compiled with the new bound; the next pass rewrites every output
                continue
            count = int(s.stats.numpy()[STAT_SPRINGS])
            if count <= s.edge_capacity:
                return count
            s.grow_edges(count)
            self._record()

    @property
    def boundary_queue(self) -> bool:
        """Whether the boundary response runs in two passes (fixed at construction: the queue is sized then)."""
        return self._boundary_queue

    @property
    def verlet(self) -> bool:
        """Whether the gather pass reads a Verlet candidate list (``verlet_skin`` > 0)."""
        return self.force_pass == "gather" and self.verlet_skin > 0

    def invalidate_list(self) -> None:
        """Force a candidate-list rebuild at the next iteration (after a kick: moves are unbounded)."""
        self._list_valid = False

    def _ensure_list(self, threshold: float) -> None:
        """Rebuild the candidate list when a pair within ``threshold`` might be missing from it.

        The list holds every pair within D_build + skin of the temporary positions it was built
        on. While 2 x (the largest drift of a temporary position since the build) plus the growth
        of D stays under the skin, every pair within D is in the list. The drift of this
        iteration's positions is measured by the predict kernel but read back only with the
        iteration's statistics, so the bound used is the previous iteration's measured drift plus
        the most one iteration can add, (1 + damping) s_k + damping s_(k-1) (s: the largest move of
        an iteration): no extra synchronisation, and still exact.
        """
        s_last, s_prev = self._speeds
        if list_covers(self._list_valid, self._drift, s_last, s_prev, self.const.damping, threshold,
                       self._list_threshold, self._list_skin):
            return
        s = self.state
        skin = self.verlet_skin * self._cell(threshold)
        radius = threshold + skin
        self.threshold = threshold
        cell = self._cell(radius)
        if self.reorder_every and self.list_builds % self.reorder_every == 0:
            self.reorder(cell)
        self.grid.build(s.t, cell)
        while True:
            if s.candidate_slots == 0:
                s.grow_candidates(32)
                self._record()
            s.candidate_overflow.zero_()
            self._build_list.set_param_by_name("radius", radius)
            self._build_list.launch()
            needed = int(s.candidate_overflow.numpy()[0])
            if needed == 0:
                break
            s.grow_candidates(int(needed * 1.25) + 4)
            self._record()
        wp.copy(s.t_build, s.t)
        s.motion_partial.zero_()  # this iteration's drift was measured against the old t_build
        self._list_valid = True
        self._list_threshold = threshold
        self._list_skin = skin
        self._drift = 0.0
        self.list_builds += 1

    def reorder(self, cell: float) -> None:
        """Sort the node slots by the cell (of width ``cell``) of their temporary position.

        Neighbours then sit together in memory, so the spring pass reads them coalesced. Each
        slot's node is kept in ``state.ids``; every host view is in node order.
        """
        s = self.state
        self._sorter = self._sorter or SlotSorter(s)
        dims = slot_grid_dims(self.extent, cell)
        self._sorter.sort(reorder.cell_keys, [s.t, wp.vec3(*self.origin), 1.0 / cell, *dims])
        self.reorders += 1

    def springs_now(self) -> np.ndarray:
        """(E, 2) int32 springs of the current iteration (from its temporary positions), sorted."""
        if self.force_pass == "gather":
            count = self._write_springs(from_list=self.verlet)
        else:
            count = self._buffered
        return self.state.spring_pairs(count)

    def _set_force_params(self, launch, l0: float, threshold: float, mean_valence: float) -> None:
        """Put l0, D, k = 1 / max(mean valence, guard) and k_a = ratio k (and the strut test's tolerance, where the
        kernel has one) into ``launch``."""
        k = 1.0 / max(mean_valence, self.const.min_mean_valence)
        for name, value in (("l0", l0), ("threshold", threshold), ("k", k), ("k_a", self.const.attraction_ratio * k)):
            launch.set_param_by_name(name, value)
        if launch is self._gather:
            launch.set_param_by_name("strut_tolerance", self.strut_tolerance)

    def apply_spring_forces(self, count: int, l0: float, threshold: float, mean_valence: float) -> None:
        """Scatter pass: f = sum over the buffer's springs (atomics); v += f."""
        self.state.f.zero_()
        if count:
            self._forces.set_dim(count)
            self._set_force_params(self._forces, l0, threshold, mean_valence)
            self._forces.launch()
        self._add_forces.launch()

    def gather_spring_forces(self, l0: float, threshold: float, mean_valence: float) -> None:
        """Gather pass: each node sums the forces of its springs into v (grid built on t)."""
        self._set_force_params(self._gather, l0, threshold, mean_valence)
        self._gather.launch()

    def gather_from_list(self, l0: float, threshold: float, mean_valence: float) -> None:
        """Gather pass over the Verlet candidate list (built on t by :meth:`_ensure_list`), after the strut test of
        its pairs within D (where the envelope needs one)."""
        if self._flags is not None:
            self._flags.set_param_by_name("threshold", threshold)
            self._flags.set_param_by_name("strut_tolerance", self.strut_tolerance)
            self._flags.launch()
        self._set_force_params(self._list_gather, l0, threshold, mean_valence)
        self._list_gather.launch()

    def apply_boundary(self, pad_height: float, inset: float = 0.0) -> None:
        """The envelope's and the pad's response (``inset`` > 0: the contracted envelope's, the pad at the top)."""
        launches = (self._free_or_queue, self._queued) if self.boundary_queue else (self._boundary,)
        for launch in launches:
            launch.set_param_by_name("pad_height", pad_height)
            launch.set_param_by_name("inset", inset)
            launch.launch()

    def move(self) -> None:
        """x += v, v *= damping, then the valence and speed reductions (results stay on the device)."""
        self._move.launch()
        self._valence_stats.launch()

    def read_stats(self) -> IterationStats:
        """Copy the reductions to the host (one synchronisation)."""
        wp.copy(self._stats_host, self.state.stats)
        wp.synchronize_device(self.device)
        st, motion = self._stats_view, self._motion_view
        self._drift = float(motion[1])
        if st[STAT_DEGREE_SUM] < 0:
            raise CapacityError(f"the valence sum of {self.state.n:,} nodes overflowed its int32 counter")
        return IterationStats(int(st[STAT_DEGREE_SUM]) // 2, int(st[STAT_MIN_VALENCE]), int(st[STAT_MAX_VALENCE]),
                              float(motion[0]), int(st[STAT_BELOW]), int(st[STAT_ABOVE]), self.valence_band)

    def rows(self) -> tuple[wp.array, wp.array]:
        """The last iteration's reductions as the controller reads them (on the device): int32 (1, WS) valence counts
        and float32 (1, WM) speed and drift, the one row of a worlds stepper's (kernels/worlds.py)."""
        if self._rows is None:  # made and recorded once: this runs every iteration
            self._rows = (wp.zeros((1, kworlds.WS_COLUMNS), dtype=wp.int32, device=self.device),
                          wp.zeros((1, kworlds.WM_COLUMNS), dtype=wp.float32, device=self.device))
            self._rows_launch = wp.launch(kworlds.stats_rows, 1, inputs=[self.state.stats], outputs=list(self._rows),
                                          device=self.device, record_cmd=True)
        self._rows_launch.launch()
        return self._rows

    def kick(self, sigma: float, seed: int) -> None:
        """Add a Gaussian velocity (std ``sigma`` per axis) to every node."""
        s = self.state
        wp.launch(integrate.gaussian_kick, s.n, inputs=[s.v, s.ids, sigma, seed], device=self.device)
        self.invalidate_list()

    def step(self, l0: float, pad_height: float, mean_valence: float, inset: float = 0.0) -> IterationStats:
        """One full iteration at rest length ``l0`` with the pad at ``pad_height`` (or the envelope contracted by
        ``inset``)."""
        threshold = self.const.c_D * l0
        self.strut_tolerance = self.strut_ratio * l0 if self.strut_ratio >= 0 else -1.0
        self.predict(threshold)
        if self.verlet:
            self._ensure_list(threshold)
            self.threshold = threshold
            wp.copy(self.state.stats, self._stats_init)
            self.gather_from_list(l0, threshold, mean_valence)
        elif self.force_pass == "gather":
            self.build_grid(threshold)
            wp.copy(self.state.stats, self._stats_init)
            self.gather_spring_forces(l0, threshold, mean_valence)
        else:
            count = self.rebuild_springs(threshold, l0)
            self.apply_spring_forces(count, l0, threshold, mean_valence)
        self.apply_boundary(pad_height, inset)
        self.move()
        self.last = self.read_stats()
        self._speeds = (self.last.max_speed, self._speeds[0])
        return self.last


class SlotSorter:
    """Scratch arrays of a :class:`LatticeState`'s slot sort: keys from a cell-key kernel, a radix sort, the permute."""

    def __init__(self, state: LatticeState):
        d, n = state.device, state.n
        self.state = state
        self.keys = wp.zeros(2 * n, dtype=wp.int32, device=d)  # radix_sort_pairs needs twice the length
        self.order = wp.zeros(2 * n, dtype=wp.int32, device=d)
        self.arrays = {name: wp.zeros_like(getattr(state, name)) for name in PERMUTED}

    def sort(self, key_kernel, key_inputs: list) -> None:
        """Launch ``key_kernel(*key_inputs, keys, slots)``, then move every slot to its place in key order."""
        s, d, n = self.state, self.state.device, self.state.n
        wp.launch(key_kernel, n, inputs=key_inputs, outputs=[self.keys, self.order], device=d)
        wp.utils.radix_sort_pairs(self.keys, self.order, n)
        wp.launch(reorder.permute_nodes, n, inputs=[self.order, *(getattr(s, k) for k in PERMUTED)],
                  outputs=[self.arrays[k] for k in PERMUTED], device=d)
        for name in PERMUTED:
            wp.copy(getattr(s, name), self.arrays[name])


PERMUTED = ("x", "v", "t", "clearance", "ids", "reach", "concave_reach", "speed")
"""The per-slot arrays a slot sort moves (in ``reorder.permute_nodes``'s order)."""


def slot_grid_dims(extent: np.ndarray, cell: float, worlds: int = 1) -> list[int]:
    """Cells per axis of the sort keys at ``cell`` width, halved until ``worlds`` x cells fits an int32 key."""
    dims = [max(int(np.ceil(e / cell)), 1) for e in extent]
    while worlds * dims[0] * dims[1] * dims[2] >= 2**31 - 1:
        dims = [max(k // 2, 1) for k in dims]
    return dims


FORCE_PASSES = ("gather", "scatter")


def sample_inside(envelope: Envelope, n: int, rng: np.random.Generator, device, winding_accuracy: float = 2.0,
                  sign_mode: int = 0) -> np.ndarray:
    """(n, 3) float64 positions uniform in the envelope's volume (rejection in the bounding box).

    Candidates come from ``rng`` on the host, so the same seed gives the same positions on
    every device; the inside test is the winding-number kernel.
    """
    lo, hi = envelope.bounds
    fill = max(envelope.volume / float(np.prod(hi - lo)), 1e-6)
    mesh = envelope.warp_mesh(device)
    max_dist = float(4.0 * np.linalg.norm(hi - lo) + 1.0)
    out: list[np.ndarray] = []
    have, drawn = 0, 0
    while have < n:
        if drawn > 1000 * (n + 16) / fill:
            raise EnvelopeError(f"envelope {envelope.source!r}: no point of the bounding box tests inside it "
                                f"({drawn} drawn, {have} inside)")
        batch = int(math.ceil((n - have) / fill * 1.2)) + 16
        pts = (lo + rng.random((batch, 3)) * (hi - lo)).astype(np.float32).astype(np.float64)
        drawn += batch
        inside = wp.zeros(batch, dtype=wp.int32, device=device)
        wp.launch(boundary.classify_inside, batch,
                  inputs=[mesh.id, wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device),
                          max_dist, FEATURE_EPS, winding_accuracy, sign_mode], outputs=[inside], device=device)
        keep = pts[inside.numpy().astype(bool)]
        out.append(keep)
        have += len(keep)
    return np.concatenate(out)[:n]
