"""The one stepper: the device state of 1..B lattices ("worlds") and their iteration (a run alone is a batch of one).

    t = x + v -> Verlet candidate list on t (rebuilt when the moves since its build could have used its skin up)
    -> [strut test of the pairs near a concave surface] -> springs and their forces into v (fixed point)
    -> boundary and pad response into v (one pass, or the nodes that need a mesh query queued first)
    -> x += v, v *= damping -> per-world valence counts, largest speed and drift

Each world has its own nodes, envelope (shared where the same), l0, pad, mean valence, valence band and constants;
the launches, the spring buffer and the hash grid (grouped by world where there are several) are shared. Force sums
are fixed point, so a world's lattice is bit-identical to the same scene run alone, whatever the other worlds do.
The iteration is replayed from two captured graphs (CUDA graphs; Warp's replay on the CPU) around the host's
candidate-list decision, or launched kernel by kernel (``graph=False``): the same lattice either way.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import warp as wp

from warp_lattice.engine.iteration import (
    BOUNDARY_ROUNDS,
    FEATURE_EPS,
    REDUCE_THREADS,
    IterationStats,
    SlotSorter,
    StepConstants,
    concave_reach,
    force_scale,
    grid_dimensions,
    list_covers,
    queue_by_default,
    slot_grid_dims,
    strut_test,
)
from warp_lattice.engine.state import MOTION_SLOTS, LatticeState
from warp_lattice.errors import CapacityError, ParamError
from warp_lattice.kernels import boundary, forces, integrate, reduce, reorder, rows, springs, struts
from warp_lattice.scene.envelope import Envelope

_BIG = np.iinfo(np.int32).max


@dataclass(frozen=True)
class WorldSpec:
    """One world: its initial positions and what its iteration uses."""

    positions: np.ndarray
    """(n, 3) initial positions, scene units (only their count, where the stepper is given a state)."""
    envelope: Envelope
    constants: StepConstants
    valence_band: tuple[int, int] = (3, 12)


@dataclass(frozen=True)
class WorldStats:
    """What one iteration reports, per world: (B,) arrays."""

    springs: np.ndarray
    """int64, springs (half the valence sum)."""
    min_valence: np.ndarray
    max_valence: np.ndarray
    below: np.ndarray
    above: np.ndarray
    max_speed: np.ndarray
    """float64, the largest |v| of the world's move, scene units per iteration."""

    def of(self, w: int, band: tuple[int, int]) -> IterationStats:
        """World ``w``'s numbers as one lattice's :class:`~warp_lattice.engine.iteration.IterationStats`."""
        return IterationStats(int(self.springs[w]), int(self.min_valence[w]), int(self.max_valence[w]),
                              float(self.max_speed[w]), int(self.below[w]), int(self.above[w]), band)


@dataclass
class StepperRecord:
    """What a checkpoint keeps of a one-world stepper beside the device arrays: the candidate list's validity and
    the motion it was last judged on, the counters, and the last iteration's numbers. Its plain form keeps the keys
    checkpoints have always had."""

    list_builds: int = 0
    reorders: int = 0
    threshold: float = 0.0
    """D of the last iteration, scene units."""
    list_valid: bool = False
    list_threshold: float = 0.0
    """D the candidate list was built at."""
    list_skin: float = 0.0
    drift: float = 0.0
    """The largest drift of a temporary position since the list's build, last measured."""
    speeds: tuple[float, float] = (0.0, 0.0)
    """The largest move of the last iteration and of the one before."""
    last: dict = field(default_factory=dict)
    """The last iteration's :class:`IterationStats` as a dict (empty before the first)."""

    def to_plain(self) -> dict:
        plain = {"list_builds": self.list_builds, "reorders": self.reorders, "threshold": self.threshold,
                 "_list_valid": self.list_valid, "_list_threshold": self.list_threshold,
                 "_list_skin": self.list_skin, "_drift": self.drift, "_speeds": list(self.speeds)}
        if self.last:
            plain["last"] = dict(self.last)
        return plain

    @classmethod
    def from_plain(cls, plain: dict) -> StepperRecord:
        speeds = plain.get("_speeds", (0.0, 0.0))
        return cls(int(plain.get("list_builds", 0)), int(plain.get("reorders", 0)), float(plain.get("threshold", 0.0)),
                   bool(plain.get("_list_valid", False)), float(plain.get("_list_threshold", 0.0)),
                   float(plain.get("_list_skin", 0.0)), float(plain.get("_drift", 0.0)),
                   (float(speeds[0]), float(speeds[1])),
                   dict(plain["last"]) if isinstance(plain.get("last"), dict) else {})


def _valence_overflow(nodes: int) -> CapacityError:
    """The one-line error of a world whose int32 valence sum wrapped (``nodes``: the batch's nodes in all)."""
    return CapacityError(f"a world's valence sum overflowed its int32 counter ({nodes:,} nodes)")


class Stepper:
    """The device state of B worlds (one :class:`LatticeState` of all their nodes) and their iteration.

    ``state`` (optional): a :class:`LatticeState` whose slots already hold the worlds' nodes (restored from a
    checkpoint, say), used instead of one built from the specs' positions (then only their lengths count).
    ``verlet_skin``: the candidate list's radius is D (1 + skin) (0: rebuilt every iteration). ``reorder_every``:
    the slots are sorted by hash cell at every this-many list builds of all worlds (0: never). ``graph``: replay
    the iteration from captured graphs (None: yes). ``boundary_queue``: the boundary response in two passes
    (None: :func:`~warp_lattice.engine.iteration.queue_by_default` of the nodes in all).

    Attributes:
        state: the nodes of every world, world w in slots ``start[w]:start[w + 1]`` (ids: global node index).
        start: (B + 1,) int64 host array of slot offsets; ``start_dev`` the same, int32 on the device.
        active: (B,) int32 device array; 0 once :meth:`finish` was called for the world.
        stats: (B, WS_COLUMNS) int32 device array, the last iteration's valence counts and the float32 bits of its
            largest speed and drift (kernels/rows.py): what the controller reads, on the device.
    """

    def __init__(self, specs: Sequence[WorldSpec], device, edge_capacity: int, verlet_skin: float = 0.25,
                 reorder_every: int = 1, graph: bool | None = None, boundary_queue: bool | None = None,
                 state: LatticeState | None = None):
        if not specs:
            raise ParamError("a batch needs at least one world")
        if verlet_skin < 0:
            raise ParamError("simulation.verlet_skin must be >= 0")
        shared = {(s.constants.winding_accuracy, s.constants.sign_mode) for s in specs}
        if len(shared) > 1:
            raise ParamError("the worlds of a batch must share simulation.winding_accuracy and simulation.sign_mode")
        self.specs = list(specs)
        self.b = b = len(specs)
        self.device = d = wp.get_device(device)
        sizes = np.array([len(s.positions) for s in specs], dtype=np.int64)
        self.start = np.concatenate([[0], np.cumsum(sizes)])
        if state is not None and state.n != int(self.start[-1]):
            raise ParamError(f"the given state holds {state.n} nodes, the worlds {int(self.start[-1])}")
        self.state = st = state if state is not None else LatticeState(
            np.concatenate([np.asarray(s.positions) for s in specs]), device, edge_capacity)
        self.start_dev = wp.array(self.start.astype(np.int32), dtype=wp.int32, device=d)
        self.world = wp.array(np.repeat(np.arange(b, dtype=np.int32), sizes), dtype=wp.int32, device=d) \
            if b > 1 else None
        """(N,) int32, the world of each slot: the hash grid's groups (None for one world: no groups)."""
        self._active = np.ones(b, dtype=np.int32)
        self.active = wp.array(self._active, dtype=wp.int32, device=d)
        self.verlet_skin, self.reorder_every = float(verlet_skin), int(reorder_every)
        c = [s.constants for s in specs]
        self.c_D = np.array([k.c_D for k in c])
        self.ratio = np.array([k.attraction_ratio for k in c])
        self.min_mean_valence = np.array([k.min_mean_valence for k in c])
        self.damping = np.array([k.damping for k in c])
        self.spacing = np.array([k.spacing for k in c])
        self.look_ahead = np.array([k.look_ahead for k in c])
        self.bands = [(int(s.valence_band[0]), int(s.valence_band[1])) for s in specs]
        tests = [strut_test(s.constants, s.envelope, d) for s in specs]
        self.strut_ratio = np.array([ratio for ratio, _ in tests])
        """Per world, the strut test's tolerance per unit of l0 (-1: no test, a convex envelope)."""
        self._concaves = [mesh for _, mesh in tests]  # kept alive: the ids below point into them
        self.concaves = wp.array(np.array([0 if m is None else m.id for m in self._concaves], dtype=np.uint64),
                                 dtype=wp.uint64, device=d)
        self.concave_max = wp.array(np.array([concave_reach(s.constants) if m is not None else -1.0
                                              for s, m in zip(specs, self._concaves, strict=True)], np.float32),
                                    dtype=wp.float32, device=d)
        self.strut_tests = any(m is not None for m in self._concaves)
        if self.strut_tests and not st.needs_cut:
            st.needs_cut = True
            if st.candidate_slots:
                st.grow_candidates(st.candidate_slots)
        self.winding_accuracy, self.sign_mode = c[0].winding_accuracy, c[0].sign_mode
        meshes: dict[int, wp.Mesh] = {}
        for s in specs:
            meshes.setdefault(id(s.envelope), s.envelope.warp_mesh(d))
        self._meshes = meshes
        self.meshes = wp.array(np.array([meshes[id(s.envelope)].id for s in specs], dtype=np.uint64),
                               dtype=wp.uint64, device=d)
        bounds = np.array([np.concatenate(s.envelope.bounds) for s in specs], dtype=np.float64)
        diag = np.linalg.norm(bounds[:, 3:] - bounds[:, :3], axis=1)
        self.max_dist = wp.array((4.0 * diag + 1.0).astype(np.float32), dtype=wp.float32, device=d)
        self.pad_tolerance = wp.array((1e-6 * diag).astype(np.float32), dtype=wp.float32, device=d)
        self.force_scale = wp.array(np.array([force_scale(s.envelope) for s in specs]), dtype=wp.float64, device=d)
        self.band = wp.array(np.array(self.bands, dtype=np.int32), dtype=wp.int32, device=d)
        self.origin, hi = bounds[:, :3].min(axis=0), bounds[:, 3:].max(axis=0)
        self.extent = hi - self.origin
        self.grid = wp.HashGrid(*grid_dimensions(self.extent, float(self.spacing.min()), st.n), device=d)
        self.boundary_queue = bool(queue_by_default(d, st.n) if boundary_queue is None else boundary_queue)
        """Whether the boundary response runs in two passes (fixed at construction: the queue is sized then)."""
        self._queue = wp.zeros(st.n if self.boundary_queue else 1, dtype=wp.int32, device=d)
        self._queued = wp.zeros(1, dtype=wp.int32, device=d)
        self._edge_count = wp.zeros(1, dtype=wp.int32, device=d)
        """Springs the last snapshot's spring pass wrote (counting past the buffer's capacity)."""
        pinned = d.is_cuda
        # pinned host buffers and their numpy views (made once: a view costs microseconds an iteration)
        self._wf_host = wp.zeros((b, rows.WF_COLUMNS), dtype=wp.float32, device="cpu", pinned=pinned)
        self._wf_view = self._wf_host.numpy()
        self.wf = wp.zeros((b, rows.WF_COLUMNS), dtype=wp.float32, device=d)
        self._radius_host = wp.zeros(b, dtype=wp.float32, device="cpu", pinned=pinned)
        self.radius = wp.zeros(b, dtype=wp.float32, device=d)
        init = np.zeros((b, rows.WS_COLUMNS), dtype=np.int32)
        init[:, rows.WS_MIN] = _BIG
        self._stats_init = wp.array(init, dtype=wp.int32, device=d)
        self.stats = wp.zeros((b, rows.WS_COLUMNS), dtype=wp.int32, device=d)
        self.slots = int(min(MOTION_SLOTS, max(1, int(sizes.max()) // 64)))
        """Partial rows of a world's statistics (1 for small worlds): the reductions' atomics spread over them."""
        self.partial = wp.array(np.repeat(init, self.slots, axis=0), dtype=wp.int32, device=d)
        """(B x slots, WS_COLUMNS) int32, the partial rows (reset by ``reduce.fold``)."""
        self._stats_host = wp.zeros((b, rows.WS_COLUMNS), dtype=wp.int32, device="cpu", pinned=pinned)
        self._stats_view = self._stats_host.numpy()
        self._motion_view = self._stats_view[:, rows.WS_SPEED:rows.WS_DRIFT + 1].view(np.float32)
        """(B, 2) float32 view of the largest speed and drift."""
        self._rebuild_host = wp.zeros(b, dtype=wp.int32, device="cpu", pinned=pinned)
        self.rebuild = wp.zeros(b, dtype=wp.int32, device=d)
        self._kick_host = wp.zeros(b, dtype=wp.float32, device="cpu", pinned=pinned)
        self._seed_host = wp.zeros(b, dtype=wp.int32, device="cpu", pinned=pinned)
        self.kick_sigma = wp.zeros(b, dtype=wp.float32, device=d)
        self.kick_seed = wp.zeros(b, dtype=wp.int32, device=d)
        self.threshold = np.zeros(b)
        self._list_valid = np.zeros(b, dtype=bool)
        self._list_threshold = np.zeros(b)
        self._list_skin = np.zeros(b)
        self._drift = np.zeros(b)
        self._speeds = (np.zeros(b), np.zeros(b))
        self.list_builds = 0
        self.reorders = 0
        self._sorter: SlotSorter | None = None
        self._rebuilt = np.zeros(b, dtype=bool)
        self.last: WorldStats | None = None
        self.last_one: IterationStats | None = None
        """The last iteration's numbers of world 0 (:meth:`step_one`, or restored from a checkpoint)."""
        self.graph = True if graph is None else bool(graph)
        """Replay the iteration's launches as two captured graphs (CUDA graphs; Warp's replay on the CPU)."""
        self._graphs: dict[str, object] = {}
        self._graph_key = None

    @classmethod
    def one(cls, state: LatticeState, envelope: Envelope, constants: StepConstants,
            valence_band: tuple[int, int] = (3, 12), **options) -> Stepper:
        """The stepper of one lattice already in ``state`` (a batch of one world)."""
        spec = WorldSpec(np.empty((state.n, 3)), envelope, constants, valence_band)
        return cls([spec], state.device, state.edge_capacity, state=state, **options)

    # -- per-iteration inputs ------------------------------------------------------------------
    def _cell(self, radius: np.ndarray) -> np.ndarray:
        """Per-world hash-grid cell width for ``radius``: never below half the node spacing (l0 starts at 0)."""
        return np.maximum(radius, 0.5 * self.spacing)

    def _set_inputs(self, l0: np.ndarray, pad: np.ndarray, mean_valence: np.ndarray, inset) -> None:
        """Write the iteration's per-world floats: D = c_D l0, k = 1 / max(mean valence, guard), k_a = ratio k, the
        pad, the damping, the strut test's tolerance and the inset (the same float64 expressions as
        :meth:`step_one`'s)."""
        threshold = self.c_D * l0
        k = 1.0 / np.maximum(mean_valence, self.min_mean_valence)
        h = self._wf_view
        h[:, rows.WF_L0] = l0
        h[:, rows.WF_THRESHOLD] = threshold
        h[:, rows.WF_K] = k
        h[:, rows.WF_KA] = self.ratio * k
        h[:, rows.WF_PAD] = pad
        h[:, rows.WF_DAMPING] = self.damping
        h[:, rows.WF_STRUT] = np.where(self.strut_ratio >= 0, self.strut_ratio * l0, -1.0)
        h[:, rows.WF_INSET] = inset
        h[:, rows.WF_LOOK_AHEAD] = self.look_ahead
        self.threshold = threshold

    def finish(self, w: int) -> None:
        """World ``w`` stops moving (its arrays keep its last state)."""
        self._active[w] = 0
        wp.copy(self.active, wp.array(self._active, dtype=wp.int32, device="cpu"))

    @property
    def active_mask(self) -> np.ndarray:
        return self._active.astype(bool)

    # -- the Verlet candidate list -------------------------------------------------------------
    def invalidate_list(self) -> None:
        """Every world rebuilds its candidate list at the next iteration (after a kick: moves are unbounded)."""
        self._list_valid[:] = False

    def _ensure_list(self) -> None:
        """Rebuild the candidate lists of the active worlds where a pair within D might be missing.

        The list holds every pair within D_build + skin of the temporary positions it was built on. While
        2 x (the largest drift of a temporary position since the build) plus the growth of D stays under the skin,
        every pair within D is in it. The drift of this iteration is measured by the predict kernel but read back
        only with the iteration's statistics, so the bound used is the last measured drift plus the most one
        iteration can add, (1 + damping) s_k + damping s_(k-1) (s: the largest move of an iteration): no extra
        synchronisation, and still exact. The hash grid (all worlds, grouped) is rebuilt whenever some world
        rebuilds; only those worlds' candidates are searched. A reorder moves every slot, so it comes with a
        rebuild of all.
        """
        s_last, s_prev = self._speeds
        act = self.active_mask
        ok = list_covers(self._list_valid, self._drift, s_last, s_prev, self.damping, self.threshold,
                         self._list_threshold, self._list_skin)
        need = act & ~ok
        if not need.any():
            return
        s = self.state
        skin = self.verlet_skin * self._cell(self.threshold)
        radius = self.threshold + skin
        cell = float(self._cell(radius)[act].max())
        if self.reorder_every and need.sum() == act.sum() and self.list_builds % self.reorder_every == 0:
            self.reorder(cell)
        self._radius_host.numpy()[:] = radius
        wp.copy(self.radius, self._radius_host)
        self._rebuild_host.numpy()[:] = need
        wp.copy(self.rebuild, self._rebuild_host)
        self.grid.build(s.t, cell, groups=self.world)
        while True:
            if s.candidate_slots == 0:
                s.grow_candidates(32)
            s.candidate_overflow.zero_()
            wp.launch(springs.build_candidates, s.n,
                      inputs=[self.grid.id, int(self.world is not None), s.t, self.start_dev, self.rebuild,
                              s.t_build, self.radius, s.candidates, s.candidate_count, s.candidate_overflow],
                      device=self.device)
            needed = int(s.candidate_overflow.numpy()[0])
            if needed == 0:
                break
            s.grow_candidates(int(needed * 1.25) + 4)  # a new list: every active world builds again
            need = act.copy()
            self._rebuild_host.numpy()[:] = need
            wp.copy(self.rebuild, self._rebuild_host)
        self._rebuilt = need
        self._list_valid[need] = True
        self._list_threshold[need] = self.threshold[need]
        self._list_skin[need] = skin[need]
        self._drift[need] = 0.0
        self.list_builds += 1

    def reorder(self, cell: float) -> None:
        """Sort the slots of each world by hash cell (world-major keys: each world keeps its slot range).

        Neighbours then sit together in memory, so the spring pass reads them coalesced. Each slot's node is kept
        in ``state.ids``; every host view is in node order.
        """
        s = self.state
        self._sorter = self._sorter or SlotSorter(s)
        dims = slot_grid_dims(self.extent, cell, self.b)
        self._sorter.sort(reorder.cell_keys, [s.t, self.start_dev, wp.vec3(*self.origin), 1.0 / cell, *dims])
        self.reorders += 1

    # -- the iteration -------------------------------------------------------------------------
    def _predict(self) -> None:
        """Per-world inputs to the device, then the temporary positions and each world's drift."""
        s, d = self.state, self.device
        wp.copy(self.wf, self._wf_host)
        if self.strut_tests:  # the strut test's bounds, from the last t (before it is overwritten)
            wp.launch(struts.strut_reach, s.n, inputs=[self.concaves, s.x, s.v, s.t, s.clearance, self.start_dev,
                                                          self.active, self.wf, self.concave_max, s.reach,
                                                          s.concave_reach, s.speed], device=d)
        wp.launch(integrate.predict, s.n, inputs=[s.x, s.v, self.start_dev, self.active, self.wf, s.t_build, s.t,
                                                  self.slots, self.partial], device=d)

    def _forces_to_stats(self) -> None:
        """Springs and forces, boundary, move, the reductions and their copies to the host (no synchronisation)."""
        s, d = self.state, self.device
        up = wp.vec3(0.0, 0.0, 1.0)
        wp.copy(self.stats, self._stats_init)
        if self.strut_tests:
            wp.launch(struts.strut_flags, s.n,
                      inputs=[self.meshes, s.t, s.candidates, s.candidate_count, self.start_dev, self.active, self.wf,
                              s.reach, s.concave_reach, s.speed, self.concave_max, self.max_dist, FEATURE_EPS,
                              self.winding_accuracy, self.sign_mode, s.cut], device=d)
        wp.launch(forces.gather, s.n,
                  inputs=[s.t, s.candidates, s.candidate_count, self.start_dev, self.active, self.wf,
                          self.force_scale, s.v, s.valence, int(self.strut_tests), s.cut], device=d)
        if self.boundary_queue:
            self._queued.zero_()
            wp.launch(boundary.respond_or_queue, s.n, inputs=[s.x, s.v, s.clearance, self.start_dev, self.active,
                                                               self.wf, up, self._queue, self._queued], device=d)
            wp.launch(boundary.respond_to_queued, s.n,
                      inputs=[self.meshes, s.x, s.v, s.clearance, self.start_dev, self.wf, self.max_dist,
                              self.pad_tolerance, up, FEATURE_EPS, self.winding_accuracy, self.sign_mode,
                              BOUNDARY_ROUNDS, self._queue, self._queued], device=d)
        else:
            wp.launch(boundary.respond_to_boundary, s.n,
                      inputs=[self.meshes, s.x, s.v, s.clearance, self.start_dev, self.active, self.wf, self.max_dist,
                              self.pad_tolerance, up, FEATURE_EPS, self.winding_accuracy, self.sign_mode,
                              BOUNDARY_ROUNDS], device=d)
        wp.launch(integrate.move_and_damp, s.n, inputs=[s.x, s.v, self.start_dev, self.active, self.wf, self.slots,
                                                        self.partial], device=d)
        threads = min(s.n, REDUCE_THREADS)
        wp.launch(reduce.valence_stats, threads, inputs=[s.valence, self.start_dev, self.band, s.n, threads,
                                                         self.slots, self.partial], device=d)
        wp.launch(reduce.fold, self.b * self.slots, inputs=[self.slots, self.partial, self.stats], device=d)
        wp.copy(self._stats_host, self.stats)

    def _run(self, name: str, part) -> None:
        """Run ``part`` (a method issuing launches), from its captured graph when ``graph`` is on.

        Graphs hold array addresses: they are captured again after the candidate list is reallocated.
        """
        if not self.graph:
            part()
            return
        key = (self.state.candidates.ptr, self.state.candidate_slots, self.state.cut.ptr)
        if key != self._graph_key:
            self._graphs.clear()
            self._graph_key = key
        g = self._graphs.get(name)
        if g is None:
            try:
                wp.capture_begin(self.device)
                try:
                    part()
                finally:
                    g = wp.capture_end(self.device)
            except Exception as exc:  # a capture only records: run the launches one by one from now on
                warnings.warn(f"graph capture failed on {self.device} ({type(exc).__name__}: {exc}); the "
                              "iteration launches its kernels one by one", RuntimeWarning, stacklevel=2)
                self.graph = False
                self._graphs.clear()
                part()
                return
            self._graphs[name] = g
        wp.capture_launch(g)

    def step(self, l0: np.ndarray, pad: np.ndarray, mean_valence: np.ndarray, inset=0.0) -> WorldStats:
        """One iteration of every active world at its rest length, pad height, last mean valence and envelope inset
        ((B,) each; the inset, of compression mode "contract", may be one number for all)."""
        self._set_inputs(np.asarray(l0, dtype=np.float64), np.asarray(pad, dtype=np.float64),
                         np.asarray(mean_valence, dtype=np.float64), inset)
        self._run("predict", self._predict)
        self._rebuilt = np.zeros(self.b, dtype=bool)
        self._ensure_list()
        self._run("forces", self._forces_to_stats)
        wp.synchronize_device(self.device)
        st = self._stats_view
        if (st[:, rows.WS_DEGREE_SUM] < 0).any():
            raise _valence_overflow(self.state.n)
        speed = self._motion_view[:, 0].astype(np.float64)
        self._drift = self._motion_view[:, 1].astype(np.float64)
        self._drift[self._rebuilt] = 0.0  # measured against the old t_build; the new list starts at 0
        self._speeds = (speed, self._speeds[0])
        self.last = WorldStats(st[:, rows.WS_DEGREE_SUM].astype(np.int64) // 2, st[:, rows.WS_MIN].copy(),
                               st[:, rows.WS_MAX].copy(), st[:, rows.WS_BELOW].copy(),
                               st[:, rows.WS_ABOVE].copy(), speed)
        return self.last

    def step_one(self, l0: float, pad: float, mean_valence: float, inset: float = 0.0) -> IterationStats:
        """:meth:`step` for a batch of one world, in scalars. The same float64 arithmetic as :meth:`step`, without
        its (B,)-array work, which is most of the host's time in a small run."""
        if self.b != 1:
            raise ParamError(f"step_one steps a batch of one world, this one has {self.b}")
        threshold = float(self.c_D[0]) * l0
        k = 1.0 / max(mean_valence, float(self.min_mean_valence[0]))
        damping = float(self.damping[0])
        strut = float(self.strut_ratio[0]) * l0 if self.strut_ratio[0] >= 0 else -1.0
        self._wf_view[0] = (l0, threshold, k, float(self.ratio[0]) * k, pad, damping, strut, inset,
                            float(self.look_ahead[0]))
        self.threshold[0] = threshold
        self._run("predict", self._predict)
        self._rebuilt[0] = False
        s_last, s_prev = self._speeds
        if self._active[0]:  # the rule of _ensure_list, in scalars: rebuild only where it would
            if not list_covers(bool(self._list_valid[0]), float(self._drift[0]), float(s_last[0]),
                               float(s_prev[0]), damping, threshold, float(self._list_threshold[0]),
                               float(self._list_skin[0])):
                self._ensure_list()
        self._run("forces", self._forces_to_stats)
        wp.synchronize_device(self.device)
        st = self._stats_view[0]
        degree = int(st[rows.WS_DEGREE_SUM])
        if degree < 0:
            raise _valence_overflow(self.state.n)
        speed = float(self._motion_view[0, 0])
        self._drift[0] = 0.0 if self._rebuilt[0] else float(self._motion_view[0, 1])
        s_prev[0] = speed  # the arrays swap roles: (this speed, the last one)
        self._speeds = (s_prev, s_last)
        self.last_one = IterationStats(degree // 2, int(st[rows.WS_MIN]), int(st[rows.WS_MAX]), speed,
                                       int(st[rows.WS_BELOW]), int(st[rows.WS_ABOVE]), self.bands[0])
        return self.last_one

    def kick(self, sigma, seed) -> None:
        """Gaussian velocity kicks: world w gets std ``sigma[w]`` per axis (0: none) from stream ``seed[w]`` (one
        number each for one world); the kicked worlds rebuild their candidate lists."""
        sigma, seed = np.atleast_1d(sigma), np.atleast_1d(seed)
        self._kick_host.numpy()[:] = sigma
        self._seed_host.numpy()[:] = seed
        wp.copy(self.kick_sigma, self._kick_host)
        wp.copy(self.kick_seed, self._seed_host)
        s = self.state
        wp.launch(integrate.gaussian_kick, s.n, inputs=[s.v, s.ids, self.start_dev, self.kick_sigma, self.kick_seed],
                  device=self.device)
        self._list_valid[sigma > 0] = False

    # -- host views ------------------------------------------------------------------------------
    def positions(self) -> list[np.ndarray]:
        """Per world, (n_w, 3) float64 positions in node order."""
        x = self.state.positions()
        return [x[self.start[w]:self.start[w + 1]] for w in range(self.b)]

    def springs_now(self) -> list[np.ndarray]:
        """Per world, the (E_w, 2) int32 springs of the last iteration (from its temporary positions) in its node
        indices, sorted (empty for a finished world). The spring buffer grows until every spring fits."""
        s = self.state
        while True:
            self._edge_count.zero_()
            wp.launch(springs.springs_from_candidates, s.n,
                      inputs=[s.t, s.candidates, s.candidate_count, self.start_dev, self.active, self.wf, s.edges,
                              self._edge_count, int(self.strut_tests), s.cut],
                      device=self.device)
            count = int(self._edge_count.numpy()[0])
            if count <= s.edge_capacity:
                break
            s.grow_edges(count)
        e = s.spring_pairs(count)
        owner = np.searchsorted(self.start, e[:, 0], side="right") - 1 if len(e) else np.zeros(0, dtype=np.int64)
        out = []
        for w in range(self.b):
            ew = e[owner == w] - self.start[w]
            out.append(ew.astype(np.int32).reshape(-1, 2))
        return out

    def springs_of_one(self) -> np.ndarray:
        """World 0's springs now (:meth:`springs_now` of a batch of one)."""
        return self.springs_now()[0]

    # -- checkpoints (one world) ----------------------------------------------------------------
    def record(self) -> StepperRecord:
        """What a checkpoint keeps of this one-world stepper beside the device arrays."""
        if self.b != 1:
            raise ParamError("checkpoints hold one run: this stepper has several worlds")
        last = asdict(self.last_one) if self.last_one is not None else {}
        if last:
            last["band"] = list(last["band"])
        return StepperRecord(self.list_builds, self.reorders, float(self.threshold[0]), bool(self._list_valid[0]),
                             float(self._list_threshold[0]), float(self._list_skin[0]), float(self._drift[0]),
                             (float(self._speeds[0][0]), float(self._speeds[1][0])), last)

    def restore(self, record: StepperRecord) -> None:
        """Continue from a checkpoint's :class:`StepperRecord` (the device arrays restored into ``state``)."""
        self.list_builds, self.reorders = record.list_builds, record.reorders
        self.threshold[0] = record.threshold
        self._list_valid[0] = record.list_valid
        self._list_threshold[0] = record.list_threshold
        self._list_skin[0] = record.list_skin
        self._drift[0] = record.drift
        self._speeds = (np.array([record.speeds[0]]), np.array([record.speeds[1]]))
        if record.last:
            d = record.last
            self.last_one = IterationStats(int(d["springs"]), int(d["min_valence"]), int(d["max_valence"]),
                                           float(d["max_speed"]), int(d.get("below", 0)), int(d.get("above", 0)),
                                           tuple(d.get("band", self.bands[0])))
