"""The set-up of 1..B runs stepped together (a run alone is a batch of one): validation, initial state (or one run's
checkpoint), the one stepper, the controllers on the device, the checks, and the per-world views the host loop
(:mod:`warp_lattice.engine.loop`) reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from warp_lattice.analysis.fill import FillMeter, length_scale
from warp_lattice.devices import resolve_device
from warp_lattice.engine import checkpoint as ck
from warp_lattice.engine.compression import plan_press
from warp_lattice.engine.control import EVENTS, DeviceControl
from warp_lattice.engine.controller import Controller
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.fill_probe import FillProbe
from warp_lattice.engine.invariants import InvariantChecker
from warp_lattice.engine.iteration import IterationStats, StepConstants, sample_inside
from warp_lattice.engine.resident import ResidentLoop
from warp_lattice.engine.result import Result, Snapshot
from warp_lattice.engine.resume_checks import check_shapes
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper, WorldSpec
from warp_lattice.errors import ParamError
from warp_lattice.kernels import resident as kr
from warp_lattice.lattice import Lattice
from warp_lattice.scene.memory import check_batch_memory, estimate, free_memory
from warp_lattice.scene.registry import Scene
from warp_lattice.scene.run_length import iteration_limit
from warp_lattice.scene.scale import run_scale
from warp_lattice.scene.validate import preflight

WAKE_EVENTS = tuple(name for bit, name in EVENTS if bit & int(kr.WAKE_EVENTS.value))
"""The controllers' events the host loop acts on, those of ``kernels/resident.WAKE_EVENTS`` (a state to record): the
end of a compression and a jam kick's event need nothing of it (the kick is applied where the update is read)."""


def batchable(scenes: Sequence[Scene]) -> bool:
    """Whether these scenes can be worlds of one batch: one skin, one reorder interval, one inside test (the
    parameters the launches share)."""
    sims = [s.params.simulation for s in scenes]
    return bool(sims) and len({(m.verlet_skin, m.reorder_every, m.winding_accuracy, m.sign_mode) for m in sims}) == 1


def fill_of(envelope) -> float:
    """The share of its bounding box the envelope fills (what the memory estimate's sampling term needs)."""
    lo, hi = envelope.bounds
    return float(envelope.volume / max(float(np.prod(np.maximum(hi - lo, 1e-300))), 1e-300))


def checked(scenes: Sequence[Scene], device) -> tuple[object, list]:
    """(the Warp device, each scene's validated envelope: one object per distinct mesh), every check done before
    anything is allocated; one :class:`~warp_lattice.errors.LatticeError` per problem."""
    if not scenes:
        raise ParamError("a run needs at least one scene")
    envelopes: dict[str, object] = {}
    used, dev = [], None
    free = free_memory(resolve_device(device))  # once: each CUDA query costs about 0.2 s
    for scene in scenes:
        d, env = preflight(scene, device, free)
        if dev is not None and d != dev:
            raise ParamError("every scene of a batch runs on one device")
        dev = d
        used.append(envelopes.setdefault(ck.envelope_digest(env), env) if len(scenes) > 1 else env)
    if len(scenes) > 1:
        sims = [s.params.simulation for s in scenes]
        if len({m.verlet_skin for m in sims}) > 1 or len({m.reorder_every for m in sims}) > 1:
            raise ParamError("the scenes of a batch must share simulation.verlet_skin and simulation.reorder_every")
        check_batch_memory([(estimate(s.params, fill_of(used[k])), s.params.simulation.nodes)
                            for k, s in enumerate(scenes)], dev, *free)
    return dev, used


class Worlds:
    """B runs as the worlds of one :class:`~warp_lattice.engine.stepper.Stepper` and one
    :class:`~warp_lattice.engine.control.DeviceControl`, with their Results being built.

    ``saved``: a checkpoint to continue instead of sampling initial positions (one world only).

    Attributes (arrays of length B unless said):
        results, controllers, presses: per world.
        nodes, every, limit: int64, the worlds' node counts, sample intervals and iteration limits.
        running: bool, the worlds still iterating. iterations: int64, each world's iterations done.
        mean_valence: float64, each world's mean valence after its last iteration (the next iteration's k).
        l0, pad, inset: float64, scene units, what the last iteration used.
        stepped: bool, the world has an iteration's statistics (one done in this run, or restored).
        phase_before: Phase codes of the last iteration (before its update), for a fault's message.
    """

    def __init__(self, scenes: Sequence[Scene], device, envelopes: Sequence, *, saved: ck.Checkpoint | None = None,
                 graph: bool | None = None):
        self.scenes, self.envelopes = list(scenes), list(envelopes)
        self.b = b = len(self.scenes)
        if saved is not None and b != 1:
            raise ParamError("a checkpoint continues one run, not a batch")
        self.device = device
        specs, self.controllers, self.presses, self.results = [], [], [], []
        presses: dict = {}
        for scene, env in zip(self.scenes, self.envelopes, strict=True):
            p, sim = scene.params, scene.params.simulation
            scale = run_scale(p, env.volume)
            if saved is None:
                positions = sample_inside(env, sim.nodes, np.random.default_rng(sim.seed), device,
                                          sim.winding_accuracy, sim.sign_mode)
            else:
                positions = saved.state_arrays["x"]
            press = presses.setdefault((id(env), p.compression), plan_press(env, p.compression, device=device))
            self.presses.append(press)
            control = Controller(p.controller, p.compression, scale, pad_top=press.top, pad_bottom=press.bottom,
                                 key=stream_key(sim.seed))
            self.controllers.append(control)
            specs.append(WorldSpec(positions, env, StepConstants.of(sim, scale.spacing, control.rest_speed),
                                   (p.controller.valence_min, p.controller.valence_max)))
            self.results.append(Result(scene.name, sim.nodes, sim.seed, str(device), scale, press=press))
        sims = [s.params.simulation for s in self.scenes]
        capacity = int(sum(np.ceil(m.edge_capacity_per_node * m.nodes) for m in sims))
        state = None
        if b == 1:  # one run's state is built here, so that a checkpoint's arrays replace it before any launch
            state = LatticeState(specs[0].positions, device, edge_capacity=capacity)
            if saved is not None:
                check_shapes(saved, state)  # before any saved array reaches a kernel
                ck.restore_state(state, saved.state_arrays, saved.state_plain)
        self.stepper = Stepper(specs, device, capacity, verlet_skin=sims[0].verlet_skin,
                               reorder_every=sims[0].reorder_every, graph=graph, state=state)
        self.state = self.stepper.state
        self.checker = InvariantChecker(self.state, self.envelopes, [r.scale.L for r in self.results],
                                        sims[0].winding_accuracy, start=self.stepper.start)
        self._meters: dict = {}
        self._probe: FillProbe | None = None
        self.nodes = np.array([m.nodes for m in sims], dtype=np.int64)
        self.every = np.array([s.params.output.every for s in self.scenes], dtype=np.int64)
        self.limit = np.array([iteration_limit(s) for s in self.scenes], dtype=np.int64)
        self.iterations = np.zeros(b, dtype=np.int64)
        self.mean_valence = np.zeros(b)
        self.stepped = np.zeros(b, dtype=bool)
        self.start_iteration = 0
        """The iteration the loop starts from (a checkpoint's, else 0)."""
        if saved is not None:
            self._resume(saved)
        gates = [s.params.fill.gate for s in self.scenes]
        self.control = DeviceControl(self.controllers, device, fill_probe=self.fills if any(gates) else None,
                                     probes=gates)
        self.running = self.iterations < self.limit
        self.running &= ~self.control.done
        self._contract = np.array([p.mode == "contract" for p in self.presses])
        self._ceiling = np.array([p.ceiling for p in self.presses])
        self._rest = np.array([p.top for p in self.presses])
        self.l0 = self.control.l0
        self.pad, self.inset = self.heights(self.control.pad)
        self.phase_before = self.control.phase
        self.last_sample: list[Snapshot | None] = [None] * b
        """Each world's last sample of this run (a resumed run's samples before the checkpoint are in its log)."""
        self.last_good = self.iterations.copy()
        """Each world's iteration of its last passed check."""
        self.events: list[tuple[int, str]] = []
        """The last update's (world, event) pairs that the host acts on (:data:`WAKE_EVENTS`: a state to record)."""
        self._resident: ResidentLoop | None = None
        self.resident_iterations = np.zeros(b, dtype=np.int64)
        """int64 (B,): each world's iterations that ran resident on the device."""
        self.resident_stops = np.zeros(len(kr.STOP_NAMES), dtype=np.int64)
        """int64 (4,): the resident runs that stopped for each ``kernels.resident.STOP_NAMES`` reason."""

    def _resume(self, saved: ck.Checkpoint) -> None:
        r, env = self.results[0], self.envelopes[0]
        ck.restore_stepper(self.stepper, saved.stepper_plain)
        ck.restore_controller(self.controllers[0], saved.controller)
        self.iterations[0] = self.start_iteration = saved.iteration
        self.mean_valence[0] = saved.mean_valence
        self.stepped[0] = self.stepper.last_one is not None
        r.resumed_from = saved.iteration
        r.log = list(saved.log)
        for name, snap in saved.snapshots.items():
            r.states[name] = Snapshot(int(snap["iteration"]), snap["phase"], float(snap["l0"]),
                                      float(snap["pad_height"]), Lattice(snap["positions"], snap["edges"], env),
                                      float(snap["max_speed"]), float(snap.get("inset", 0.0)))
            r.fill[name] = self.fill(0, r.states[name].lattice)

    # -- the iteration ------------------------------------------------------------------------------
    def heights(self, pad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per world, the pad's height and the envelope's inset for the controller's pad (``Press.heights``)."""
        return (np.where(self._contract, self._ceiling, pad),
                np.where(self._contract, np.maximum(self._rest - pad, 0.0), 0.0))

    def step(self, it: int, predicted: bool = False) -> None:
        """Iteration ``it`` of every running world at its controller's l0 and pad, then the controllers' update and
        the kicks it decides. A batch of one takes the stepper's scalar path (the same arithmetic, less host
        time). ``predicted``: its temporary positions are made (a resident loop stopped at its lists)."""
        c, st = self.control, self.stepper
        if self.b == 1:
            l0 = c.l0_of()
            pad, inset = self.presses[0].heights(c.pad_of())
            self.phase_before[0] = c.phase_code_of()
            s = st.step_one(l0, pad, float(self.mean_valence[0]), inset, control=c, predicted=predicted)
            self.mean_valence[0] = 2.0 * s.springs / float(self.nodes[0])
            self.l0[0], self.pad[0], self.inset[0] = l0, pad, inset
            self.iterations[0], self.stepped[0] = it, True
        else:
            act = self.running
            self.l0 = c.l0
            self.pad, self.inset = self.heights(c.pad)
            self.phase_before = c.phase
            s = st.step(self.l0, self.pad, self.mean_valence, self.inset, control=c, predicted=predicted)
            self.mean_valence = np.where(act, 2.0 * s.springs / self.nodes, self.mean_valence)
            self.iterations[act] = it
            self.stepped |= act
        self._decided(c.decide(st.stats))

    def _decided(self, d) -> None:
        """The kicks the controllers' update decided, and its events."""
        if self.b == 1:
            if d.kick_sigma[0] > 0:
                self.stepper.kick(d.kick_sigma[0], d.kick_seed[0])
        elif np.any(d.kick_sigma[self.running] > 0):
            act = self.running
            self.stepper.kick(np.where(act, d.kick_sigma, 0.0), np.where(act, d.kick_seed, 0))
        self.events = [(k, e) for k, e in d.events if e in WAKE_EVENTS]

    # -- iterations resident on the device --------------------------------------------------------

    def resident_ready(self) -> bool:
        """Whether a resident run of iterations may begin: a world runs (the loop rebuilds the lists it needs)."""
        return bool(self.running.any())

    def run_resident(self, it: int, due: int) -> int | None:
        """Iterations it + 1 ... resident on the device, until one needs the host (``due`` at the latest); the last
        one done (None: none, the stepper has no graphs). Afterwards every view is as after that iteration. Where the
        loop stopped at an iteration's lists, the host rebuilds them (growing the buffer) and ends that iteration."""
        if self._resident is None:
            self._resident = ResidentLoop(self.stepper, self.control, self._contract, self._ceiling, self._rest)
        ran = self._resident.run(it, due, self.mean_valence)
        if ran is None:
            return None
        last, why = ran
        self.resident_stops += [(why >> k) & 1 for k in range(len(kr.STOP_NAMES))]
        if last > it:  # (a loop stopped inside its first iteration did none: the host's views are still right)
            st = self.stepper
            st.read_stats()  # (raises on a wrapped valence sum)
            used = self._resident.used_now
            act = self.running
            self.mean_valence = np.where(act, self._resident.mean_valence_now, self.mean_valence)
            self.l0, self.pad, self.inset = (used[:, k].copy() for k in (kr.RU_L0, kr.RU_PAD, kr.RU_INSET))
            self.phase_before = used[:, kr.RU_PHASE].astype(np.int8)
            self.resident_iterations[act] += last - it
            self.iterations[act] = last
            self.stepped |= act
            self._decided(self.control.decide(st.stats))
        if why & int(kr.STOP_LIST):
            last += 1
            self.step(last, predicted=True)
        return last

    def any_done(self) -> bool:
        """Whether a running world finished with the last update."""
        if self.b == 1:
            return bool(self.running[0]) and self.control.done_of(0)
        return bool((self.running & self.control.done).any())

    def stats_of(self, w: int) -> IterationStats:
        """World w's last iteration's numbers."""
        if self.b == 1:
            return self.stepper.last_one
        return self.stepper.last.of(w, self.stepper.bands[w])

    # -- host views -----------------------------------------------------------------------------
    def snapshots(self, worlds: Sequence[int], after_update: bool = False,
                  rows: Sequence[int] = ()) -> dict[int, Snapshot]:
        """The lattices of ``worlds`` now (positions after the move, springs of the last iteration), on the host,
        at the l0 and pad the last iteration used (``after_update``: those the controller left for the next). Those
        of ``rows`` (samples: log rows) carry their measures summed on the device, as a sample left there does."""
        if not worlds:
            return {}
        measured = self.stepper.strut_measures(rows) if rows else {}
        xs, es = self.stepper.positions(), self.stepper.springs_now(worlds)
        c = self.control
        l0, (pad, inset) = (c.l0, self.heights(c.pad)) if after_update else (self.l0, (self.pad, self.inset))
        out = {}
        for w in worlds:
            stats = self.stats_of(w)
            lat = Lattice(xs[w], es[w], self.envelopes[w])
            self.checker.springs(stats.springs, lat.n_edges, w)
            out[w] = Snapshot(int(self.iterations[w]), c.phase_of(w).value, float(l0[w]), float(pad[w]), lat,
                              stats.max_speed, float(inset[w]), measures=measured.get(w))
        return out

    def light_snapshots(self, worlds: Sequence[int]) -> dict[int, Snapshot]:
        """The samples of ``worlds`` now with their lattices left on the device: their measures summed there
        (:meth:`Stepper.strut_measures`), the lattices copied there (:meth:`Stepper.keep`) and read back only where
        one is asked for (:meth:`sample_with_lattice`). A world whose last sample sits in that copy and is not one of
        ``worlds`` has it read back first."""
        if not worlds:
            return {}
        for k in range(self.b):
            if k not in worlds:
                self.sample_with_lattice(k)
        self.stepper.keep(worlds)
        c, out = self.control, {}
        for w, m in self.stepper.strut_measures(worlds).items():
            stats = self.stats_of(w)
            self.checker.springs(stats.springs, m["springs"], w)
            out[w] = Snapshot(int(self.iterations[w]), c.phase_of(w).value, float(self.l0[w]), float(self.pad[w]),
                              None, stats.max_speed, float(self.inset[w]), measures=m)
        return out

    def sample_with_lattice(self, w: int) -> Snapshot | None:
        """World w's last sample, its lattice read back from the device copy where it stayed there."""
        last = self.last_sample[w]
        if last is not None and last.lattice is None:
            xs, es = self.stepper.kept()
            last = self.last_sample[w] = replace(last, lattice=Lattice(xs[w], es[w], self.envelopes[w]))
        return last

    def meter(self, w: int) -> FillMeter:
        """World w's fill meter (one meter, and one draw of sample points, per envelope and [fill] section)."""
        key = (id(self.envelopes[w]), self.scenes[w].params.fill)
        if key not in self._meters:
            self._meters[key] = FillMeter(self.envelopes[w], self.scenes[w].params.fill, self.state.device)
        return self._meters[key]

    def fill(self, w: int, lattice: Lattice, now: bool = False) -> dict:
        """The fill measures of a lattice in world w's envelope (:meth:`FillMeter.measure`). ``now``: the lattice is
        world w's as it is on the device, whose probe measures the samples' distances (read back, not the lattice's
        nodes into a k-d tree) where every one lies within its radius."""
        distances = None
        if now and lattice.n_nodes:
            s = length_scale(lattice.n_edges, lattice.lengths().mean() if lattice.n_edges else 0.0, lattice.n_nodes,
                             self.envelopes[w])
            d_surface, d_interior, _, _ = self._prober().distances([w], {w: s})[w]
            if np.isfinite(d_surface).all() and np.isfinite(d_interior).all():
                distances = (d_surface, d_interior)
        return self.meter(w).measure(lattice, distances=distances)

    def _prober(self) -> FillProbe:
        if self._probe is None:
            self._probe = FillProbe(self.stepper, [self.meter(w) for w in range(self.b)], self.envelopes)
        return self._probe

    def fills(self, worlds: Sequence[int]) -> list[bool]:
        """The controllers' fill probe: whether each of ``worlds``' lattices now fills its envelope (the verdict of
        :meth:`FillMeter.fills`, measured on the device: :class:`~warp_lattice.engine.fill_probe.FillProbe`)."""
        return self._prober().fills(worlds)
