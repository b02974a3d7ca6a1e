"""The one stepper: the device state of 1..B lattices ("worlds") and their iteration (a run alone is a batch of one).

    t = x + v -> Verlet candidate list on t (rebuilt when the moves since its build could have used its skin up)
    -> [strut test of the pairs near a concave surface] -> springs and their forces into v (fixed point)
    -> boundary and pad response into v (one pass, or the nodes that need a mesh query queued first)
    -> x += v, v *= damping -> per-world valence counts, largest speed and drift

Each world has its own nodes, envelope (shared where the same), l0, pad, mean valence, valence band, constants and
cells of the candidate search; the launches, the spring buffer and the cell grid are shared. Force sums are fixed
point, so a world's lattice is bit-identical to the same scene run alone, whatever the other worlds do.
The iteration is replayed from two captured graphs (CUDA graphs; Warp's replay on the CPU) around the host's
candidate-list decision, or launched kernel by kernel (``graph=False``), or run many at a time in the resident loop
(:mod:`warp_lattice.engine.resident`): the same lattice every way.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import warp as wp

from warp_lattice.engine.geometry import WorldGeometry
from warp_lattice.engine.iteration import (
    BOUNDARY_ROUNDS,
    FEATURE_EPS,
    REDUCE_THREADS,
    IterationStats,
    StepConstants,
    queue_by_default,
)
from warp_lattice.engine.neighbours import CandidateLists
from warp_lattice.engine.state import MOTION_SLOTS, LatticeState
from warp_lattice.engine.stepper_io import WorldSpec, WorldStats, _valence_overflow
from warp_lattice.engine.stepper_views import HostViews
from warp_lattice.errors import ParamError
from warp_lattice.kernels import boundary, forces, integrate, reduce, rows, struts
from warp_lattice.scene.envelope import Envelope

_BIG = np.iinfo(np.int32).max


class Stepper(HostViews):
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
        self.strut_fade = np.array([k.strut_fade for k in c])
        """Per world, where a strut's pull has faded to none, in strut tolerances (``simulation.strut_fade``)."""
        self.rest_speed = wp.array(np.array([k.rest_speed for k in c], np.float32), dtype=wp.float32, device=d)
        """(B,) float32: the speed counted as moving for the still test (``WS_MOVING``; 0: not counted)."""
        self.bands = [(int(s.valence_band[0]), int(s.valence_band[1])) for s in specs]
        self.geometry = g = WorldGeometry.of(specs, d)
        """The worlds' envelopes as the kernels read them (:class:`~warp_lattice.engine.geometry.WorldGeometry`)."""
        if g.strut_tests and not st.needs_cut:
            st.needs_cut = True
            if st.candidate_slots:
                st.grow_candidates(st.candidate_slots)
        self.band = wp.array(np.array(self.bands, dtype=np.int32), dtype=wp.int32, device=d)
        self.lists = CandidateLists(st, self.start_dev, self.spacing, g.origin, g.extent,
                                    verlet_skin, reorder_every, self.c_D, g.bounds)
        """The worlds' Verlet candidate lists (:mod:`warp_lattice.engine.neighbours`)."""
        self.boundary_queue = bool(queue_by_default(d, st.n) if boundary_queue is None else boundary_queue)
        """Whether the boundary response runs in two passes (fixed at construction: the queue is sized then)."""
        self._queue = wp.zeros(st.n if self.boundary_queue else 1, dtype=wp.int32, device=d)
        self._queued = wp.zeros(1, dtype=wp.int32, device=d)
        self._edge_count = wp.zeros(1, dtype=wp.int32, device=d)
        """Springs the last snapshot's spring pass wrote (counting past the buffer's capacity)."""
        self._want = wp.zeros(b, dtype=wp.int32, device=d)
        """int32 (B,): the worlds a host view of the springs reads (scratch)."""
        pinned = d.is_cuda
        # pinned host buffers and their numpy views (made once: a view costs microseconds an iteration)
        self._wf_host = wp.zeros((b, rows.WF_COLUMNS), dtype=wp.float32, device="cpu", pinned=pinned)
        self._wf_view = self._wf_host.numpy()
        self.wf = wp.zeros((b, rows.WF_COLUMNS), dtype=wp.float32, device=d)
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
        self._kick_host = wp.zeros(b, dtype=wp.float32, device="cpu", pinned=pinned)
        self._seed_host = wp.zeros(b, dtype=wp.int32, device="cpu", pinned=pinned)
        self.kick_sigma = wp.zeros(b, dtype=wp.float32, device=d)
        self.kick_seed = wp.zeros(b, dtype=wp.int32, device=d)
        self.threshold = np.zeros(b)
        """float64 (B,): each world's D of the last iteration, scene units."""
        self.last: WorldStats | None = None
        self.last_one: IterationStats | None = None
        """The last iteration's numbers of world 0 (:meth:`step_one`, or restored from a checkpoint)."""
        self.graph = True if graph is None else bool(graph)
        """Replay the iteration's launches as two captured graphs (CUDA graphs; Warp's replay on the CPU)."""
        self._graphs: dict[str, object] = {}
        self._graph_key = None
        self.control = None
        """The DeviceControl whose update runs in the iteration being stepped (None: none); its graphs are captured
        with it."""

    @classmethod
    def one(cls, state: LatticeState, envelope: Envelope, constants: StepConstants,
            valence_band: tuple[int, int] = (3, 12), **options) -> Stepper:
        """The stepper of one lattice already in ``state`` (a batch of one world)."""
        spec = WorldSpec(np.empty((state.n, 3)), envelope, constants, valence_band)
        return cls([spec], state.device, state.edge_capacity, state=state, **options)

    # -- per-iteration inputs ------------------------------------------------------------------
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
        ratio = self.geometry.strut_ratio
        h[:, rows.WF_STRUT] = np.where(ratio >= 0, ratio * l0, -1.0)
        h[:, rows.WF_INSET] = inset
        h[:, rows.WF_LOOK_AHEAD] = self.look_ahead
        h[:, rows.WF_STRUT_FADE] = np.where(ratio >= 0, ratio * self.strut_fade * l0, -1.0)
        self.threshold = threshold

    def finish(self, w: int) -> None:
        """World ``w`` stops moving (its arrays keep its last state)."""
        self._active[w] = 0
        wp.copy(self.active, wp.array(self._active, dtype=wp.int32, device="cpu"))

    @property
    def active_mask(self) -> np.ndarray:
        return self._active.astype(bool)

    # -- the Verlet candidate lists ------------------------------------------------------------
    @property
    def list_builds(self) -> int:
        return self.lists.builds

    @property
    def reorders(self) -> int:
        return self.lists.reorders

    def invalidate_list(self) -> None:
        """Every world rebuilds its candidate list at the next iteration (after a kick: moves are unbounded)."""
        self.lists.invalidate()

    def ensure_list(self) -> None:
        """Rebuild the candidate lists of the active worlds where a pair within this iteration's D might be missing
        (:meth:`CandidateLists.ensure`)."""
        self.lists.ensure(self.threshold, self.damping, self.active_mask)

    # -- the iteration -------------------------------------------------------------------------
    def _predict(self) -> None:
        """Per-world inputs to the device, then the temporary positions and each world's drift."""
        wp.copy(self.wf, self._wf_host)
        self.predict_kernels()

    def predict_kernels(self) -> None:
        """The strut test's bounds (from the last t), then the temporary positions and each world's drift."""
        s, d, g = self.state, self.device, self.geometry
        if g.strut_tests:  # the strut test's bounds, from the last t (before it is overwritten)
            wp.launch(struts.strut_reach, s.n, inputs=[g.concaves, s.x, s.v, s.t, s.clearance, self.start_dev,
                                                          self.active, self.wf, g.concave_max, s.reach,
                                                          s.concave_reach, s.speed], device=d)
        wp.launch(integrate.predict, s.n, inputs=[s.x, s.v, self.start_dev, self.active, self.wf, s.t_build, s.t,
                                                  self.slots, self.partial], device=d)

    def _forces_to_stats(self) -> None:
        """Springs and forces, boundary, move, the reductions and their copies to the host (no synchronisation)."""
        self.forces_kernels()
        self.copy_stats()
        if self.control is not None:  # the controllers' update on these statistics, in the same graph
            self.control.launch(self.stats)

    def copy_stats(self) -> None:
        """The statistics to their host copy (no synchronisation): what :meth:`read_stats` reads."""
        wp.copy(self._stats_host, self.stats)

    def forces_kernels(self) -> None:
        """Springs and forces, boundary, move, and the reductions into ``stats`` (on the device)."""
        s, d, g = self.state, self.device, self.geometry
        up = wp.vec3(0.0, 0.0, 1.0)
        wp.copy(self.stats, self._stats_init)
        if g.strut_tests:
            wp.launch(struts.strut_flags, s.n,
                      inputs=[g.meshes, s.t, s.candidates, s.candidate_count, self.start_dev, self.active, self.wf,
                              s.reach, s.concave_reach, s.speed, g.concave_max, g.max_dist, FEATURE_EPS,
                              g.winding_accuracy, g.sign_mode, s.cut], device=d)
        wp.launch(forces.gather, s.n,
                  inputs=[s.t, s.candidates, s.candidate_count, self.start_dev, self.active, self.wf,
                          g.force_scale, s.v, s.valence, int(g.strut_tests), s.cut], device=d)
        if self.boundary_queue:
            self._queued.zero_()
            wp.launch(boundary.respond_or_queue, s.n, inputs=[s.x, s.v, s.clearance, self.start_dev, self.active,
                                                               self.wf, up, self._queue, self._queued], device=d)
            wp.launch(boundary.respond_to_queued, s.n,
                      inputs=[g.meshes, s.x, s.v, s.clearance, self.start_dev, self.wf, g.max_dist,
                              g.pad_tolerance, up, FEATURE_EPS, g.winding_accuracy, g.sign_mode,
                              BOUNDARY_ROUNDS, self._queue, self._queued], device=d)
        else:
            wp.launch(boundary.respond_to_boundary, s.n,
                      inputs=[g.meshes, s.x, s.v, s.clearance, self.start_dev, self.active, self.wf, g.max_dist,
                              g.pad_tolerance, up, FEATURE_EPS, g.winding_accuracy, g.sign_mode,
                              BOUNDARY_ROUNDS], device=d)
        wp.launch(integrate.move_and_damp, s.n, inputs=[s.x, s.v, self.start_dev, self.active, self.wf,
                                                        self.rest_speed, self.slots, self.partial], device=d)
        threads = min(s.n, REDUCE_THREADS)
        wp.launch(reduce.valence_stats, threads, inputs=[s.valence, self.start_dev, self.band, s.n, threads,
                                                         self.slots, self.partial], device=d)
        wp.launch(reduce.fold, self.b * self.slots, inputs=[self.slots, self.partial, self.stats], device=d)

    def graph_of(self, name: str, part, essential: bool = True):
        """The captured graph of ``part`` (a function issuing launches), captured at its first use. None where the
        capture fails: then, for an ``essential`` part, ``graph`` is off from now on, with one warning.

        Graphs hold array addresses: they are captured again after the candidate list is reallocated.
        """
        key = (self.state.candidates.ptr, self.state.candidate_slots, self.state.cut.ptr, id(self.control))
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
                if not essential:
                    return None
                warnings.warn(f"graph capture failed on {self.device} ({type(exc).__name__}: {exc}); the "
                              "iteration launches its kernels one by one", RuntimeWarning, stacklevel=2)
                self.graph = False
                self._graphs.clear()
                return None
            self._graphs[name] = g
        return g

    def drop_graphs(self, *names: str) -> None:
        """Forget these captured graphs (captured again at their next use)."""
        for name in names:
            self._graphs.pop(name, None)

    def _run(self, name: str, part) -> None:
        """Run ``part`` (a method issuing launches), from its captured graph when ``graph`` is on."""
        g = self.graph_of(name, part) if self.graph else None
        if g is None:
            part()
        else:
            wp.capture_launch(g)

    def _predict_or_inputs(self, predicted: bool) -> None:
        """The iteration's temporary positions, or, where the resident loop made them (``predicted``), only its
        per-world inputs to the device."""
        if predicted:
            wp.copy(self.wf, self._wf_host)
        else:
            self._run("predict", self._predict)

    def step(self, l0: np.ndarray, pad: np.ndarray, mean_valence: np.ndarray, inset=0.0, control=None,
             predicted: bool = False) -> WorldStats:
        """One iteration of every active world at its rest length, pad height, last mean valence and envelope inset
        ((B,) each; the inset, of compression mode "contract", may be one number for all). ``control`` (a
        :class:`~warp_lattice.engine.control.DeviceControl` of these worlds): its update on this iteration's
        statistics runs in the iteration (read it with ``control.decide``). ``predicted``: the iteration's
        temporary positions are made already (a resident loop stopped at its lists)."""
        self.control = control
        self._set_inputs(np.asarray(l0, dtype=np.float64), np.asarray(pad, dtype=np.float64),
                         np.asarray(mean_valence, dtype=np.float64), inset)
        self._predict_or_inputs(predicted)
        self.lists.rebuilt = np.zeros(self.b, dtype=bool)
        self.ensure_list()
        self._run("forces", self._forces_to_stats)
        wp.synchronize_device(self.device)
        speed = self.read_stats()
        self.lists.measured(speed, self._motion_view[:, 1].astype(np.float64))
        return self.last

    def read_stats(self) -> np.ndarray:
        """The last iteration's statistics from their host copy into ``last`` (and ``last_one`` for one world);
        returns the largest moves, float64 (B,). A wrapped valence sum raises CapacityError."""
        st = self._stats_view
        if (st[:, rows.WS_DEGREE_SUM] < 0).any():
            raise _valence_overflow(self.state.n)
        speed = self._motion_view[:, 0].astype(np.float64)
        self.last = WorldStats(st[:, rows.WS_DEGREE_SUM].astype(np.int64) // 2, st[:, rows.WS_MIN].copy(),
                               st[:, rows.WS_MAX].copy(), st[:, rows.WS_BELOW].copy(),
                               st[:, rows.WS_ABOVE].copy(), speed, st[:, rows.WS_MOVING].copy())
        if self.b == 1:
            self.last_one = self.last.of(0, self.bands[0])
        return speed

    def step_one(self, l0: float, pad: float, mean_valence: float, inset: float = 0.0, control=None,
                 predicted: bool = False) -> IterationStats:
        """:meth:`step` for a batch of one world, in scalars. The same float64 arithmetic as :meth:`step`, without
        its (B,)-array work, which is most of the host's time in a small run."""
        if self.b != 1:
            raise ParamError(f"step_one steps a batch of one world, this one has {self.b}")
        self.control = control
        threshold = float(self.c_D[0]) * l0
        k = 1.0 / max(mean_valence, float(self.min_mean_valence[0]))
        damping = float(self.damping[0])
        ratio = float(self.geometry.strut_ratio[0])
        strut = ratio * l0 if ratio >= 0 else -1.0
        fade = ratio * float(self.strut_fade[0]) * l0 if ratio >= 0 else -1.0
        self._wf_view[0] = (l0, threshold, k, float(self.ratio[0]) * k, pad, damping, strut, inset,
                            float(self.look_ahead[0]), fade)
        self.threshold[0] = threshold
        self._predict_or_inputs(predicted)
        lists = self.lists
        lists.rebuilt[0] = False
        if self._active[0] and not lists.covers_one(threshold, damping):  # the rule of ensure, in scalars
            self.ensure_list()
        self._run("forces", self._forces_to_stats)
        wp.synchronize_device(self.device)
        st = self._stats_view[0]
        degree = int(st[rows.WS_DEGREE_SUM])
        if degree < 0:
            raise _valence_overflow(self.state.n)
        speed = float(self._motion_view[0, 0])
        lists.measured_one(speed, float(self._motion_view[0, 1]))
        self.last_one = IterationStats(degree // 2, int(st[rows.WS_MIN]), int(st[rows.WS_MAX]), speed,
                                       int(st[rows.WS_BELOW]), int(st[rows.WS_ABOVE]), self.bands[0],
                                       int(st[rows.WS_MOVING]))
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
        self.lists.invalidate(sigma > 0)
