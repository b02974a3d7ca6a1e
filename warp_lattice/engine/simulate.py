"""The host loop: validation -> initial state (or a checkpoint) -> iterations -> controller -> recorders -> Result.

Reliability (see README "Troubleshooting"): inputs are checked before any kernel runs
(:func:`~warp_lattice.scene.validate.preflight`); runtime invariants every ``checks.every`` iterations
(:mod:`warp_lattice.engine.invariants`); SIGINT/SIGTERM finish the iteration and stop cleanly
(:mod:`warp_lattice.engine.interrupts`); checkpoints hold the full state and resume bit-identically on
the CPU (:mod:`warp_lattice.engine.checkpoint`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warp_lattice.analysis.basic import basic_measurements
from warp_lattice.analysis.fill import FillMeter, fill_verdict
from warp_lattice.engine import checkpoint as ck
from warp_lattice.engine.compression import Press, plan_press
from warp_lattice.engine.control import DeviceControl
from warp_lattice.engine.controller import Controller, Phase
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.interrupts import StopOnSignals
from warp_lattice.engine.invariants import InvariantChecker, Violation
from warp_lattice.engine.iteration import StepConstants, sample_inside
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.errors import InvariantError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.registry import Scene
from warp_lattice.scene.scale import Scale, run_scale
from warp_lattice.scene.validate import preflight


@dataclass(frozen=True)
class Checks:
    """How often the runtime invariants are checked (also before every sample, state and checkpoint)."""

    every: int = 100
    """Iterations between checks for NaN / Inf in positions and velocities."""
    inside_every: int = 1000
    """Iterations between checks that every node is inside the envelope and below the pad (a mesh query a node)."""

    def __post_init__(self):
        if self.every < 1 or self.inside_every < 1:
            raise ValueError("Checks.every and Checks.inside_every must be at least 1")


@dataclass(frozen=True)
class CheckpointPolicy:
    """Where and when :func:`simulate` writes checkpoints (see :mod:`warp_lattice.engine.checkpoint`)."""

    path: str | Path
    every: int = 0
    """Iterations between checkpoints; 0: none on the way."""
    on_interrupt: bool = True
    """Write one when SIGINT/SIGTERM stops the run (after the iteration in progress)."""
    at_end: bool = False
    """Write one when the run ends unconverged at max_iterations (resume it with a larger limit)."""
    outputs: dict = field(default_factory=dict)
    """The run's output paths, recorded in the checkpoint for the user (informational)."""


@dataclass(frozen=True)
class Snapshot:
    """The lattice at one iteration, on the host."""

    iteration: int
    phase: str
    l0: float
    pad_height: float
    lattice: Lattice
    """Positions after the move; struts as built this iteration (from the temporary positions)."""
    max_speed: float
    inset: float = 0.0
    """How far the envelope was contracted (compression mode "contract"), scene units."""

    def measurements(self) -> dict:
        return {"iteration": self.iteration, "phase": self.phase, "l0": self.l0, "pad_height": self.pad_height,
                "inset": self.inset, "max_speed": self.max_speed, **basic_measurements(self.lattice)}


@dataclass
class Result:
    """The outcome of :func:`simulate`."""

    scene: str
    nodes: int
    seed: int
    device: str
    scale: Scale
    iterations: int = 0
    converged: bool = False
    interrupted: bool = False
    phase: str = Phase.GROW.value
    compressions: int = 0
    states: dict[str, Snapshot] = field(default_factory=dict)
    """``before_compression`` and ``after_compression`` (when reached)."""
    final: Snapshot | None = None
    log: list[dict] = field(default_factory=list)
    """Measurements every ``output.every`` iterations and at the last one."""
    counters: dict[str, int] = field(default_factory=dict)
    spring_buffer_regrowths: int = 0
    stepping: str = "launches"
    """How the iterations ran: ``graphs`` (replayed from captured graphs) or ``launches`` (one by one)."""
    wall_time_s: float = 0.0
    """Wall time of the run, including the part before a resume."""
    interrupted_by: str = ""
    """SIGINT, SIGTERM or KeyboardInterrupt when ``interrupted``."""
    late_signal: str = ""
    """SIGINT or SIGTERM that came while the closing files were written (they were finished first; the run is
    as it ended). The CLI then skips what it would do after the run and exits as interrupted."""
    resumed_from: int = 0
    """The checkpoint's iteration when the run was resumed (0: a fresh run)."""
    checkpoint: str = ""
    """The last checkpoint written by this run, if any..."""
    checkpoint_iteration: int = 0
    """...and its iteration."""
    invariants: dict = field(default_factory=dict)
    """Runtime checks done and what they found (see :class:`~warp_lattice.engine.invariants.InvariantCounts`)."""
    fault: dict | None = None
    """The failed invariant that stopped the run (then :func:`simulate` raises InvariantError)."""
    fill: dict[str, dict] = field(default_factory=dict)
    """The fill measures (:func:`~warp_lattice.analysis.fill.fill_measurements`) of each state and of ``final``."""
    press: Press | None = None
    """How the lattice was compressed (the pad or the contracting envelope, and why)."""
    unfilled: list[str] = field(default_factory=list)
    """Why the final lattice fails the ``[fill]`` thresholds (then, with ``fill.gate``, ``converged`` is False)."""
    run_id: str = ""
    """This run's identity (kept by a resume): in its checkpoints, its USD's metadata and its report."""
    write_failures: dict[str, dict] = field(default_factory=dict)
    """Outputs of the loop itself (the checkpoint) that could not be written: {path, error, iteration, kept}."""
    bracing: dict | None = None
    """The mechanisms of the final lattice and the struts that braced them (``Bracing.as_dict`` of
    :mod:`warp_lattice.analysis.bracing`; with ``structure.brace = false`` only the check); None when the run did not
    finish its last compression."""
    braced: Snapshot | None = None
    """The final lattice with its bracing struts (None without bracing): the rigid frame the run ends with."""


class Recorder:
    """Receives snapshots; never steers the loop. Override what you need."""

    def begin(self, scene: Scene, result: Result) -> None: ...

    def sample(self, snapshot: Snapshot) -> None: ...

    def state(self, name: str, snapshot: Snapshot) -> None: ...

    def end(self, result: Result) -> None: ...


ProgressFn = Callable[[int, Controller, object], None]


def simulate(
    scene: Scene,
    device: str = "cpu",
    recorders: Sequence[Recorder] = (),
    progress: ProgressFn | None = None,
    progress_every: int = 200,
    *,
    checks: Checks = Checks(),
    checkpoint: CheckpointPolicy | None = None,
    resume: ck.Checkpoint | str | Path | None = None,
    handle_signals: bool = True,
    graph: bool | None = None,
    watch=None,
) -> Result:
    """Run a scene to the end of its last compression (or ``max_iterations``).

    Inputs are validated first (one :class:`~warp_lattice.errors.LatticeError` per problem).
    SIGINT/SIGTERM (with ``handle_signals``, in the main thread) or Ctrl-C end the loop cleanly:
    the result says ``interrupted``, recorders still finish their files, and with a
    ``checkpoint`` policy the state is saved. ``resume`` (a checkpoint or its path) continues
    that run instead of sampling initial positions: the same scene and parameters (only
    ``simulation.max_iterations`` and ``output.every`` may change); on the CPU the result is
    bit-identical to an uninterrupted run. Recorders of a resumed run see the samples from the
    resume point on (the log and the states reached before are carried over in the result).

    ``graph``: replay each iteration from captured graphs (None, the default: yes) or launch its kernels one by one
    (False); the same lattice bit for bit.

    ``watch`` (a :class:`~warp_lattice.view.feed.LiveFeed`): asked between iterations whether it wants the lattice
    (``due()``), then handed it (``tick(...)``), which may hold the loop while a viewer pauses the run; it never
    changes the lattice.

    Raises :class:`~warp_lattice.errors.InvariantError` (after the recorders have finished, with
    the result attached) when a runtime invariant fails.
    """
    dev, envelope = preflight(scene, device)
    saved = _load_resume(resume, scene)
    run = _Run(scene, dev, envelope, saved, graph)
    result = run.result
    result.run_id = (saved.run_id if saved is not None else "") or ck.new_run_id()
    p, sim = scene.params, scene.params.simulation
    every = p.output.every
    for r in recorders:
        r.begin(scene, result)

    t0 = time.perf_counter() - (saved.wall_time_s if saved else 0.0)
    it, mean_valence = run.iteration, run.mean_valence
    stats = run.stepper.last_one if saved else None
    last: Snapshot | None = None
    last_good, phase = it, run.ctrl.phase.value
    pad, inset = run.press.heights(run.ctrl.pad)
    violation: Violation | None = None
    torn = False
    with StopOnSignals(handle_signals) as stop:
        if stop.signal_name:  # it came while the run started up: stop before the first iteration
            result.interrupted, result.interrupted_by = True, stop.signal_name
        try:
            try:
                control = run.control
                while it < sim.max_iterations and not control.done_of() and not result.interrupted:
                    it += 1
                    phase = control.phase_of().value
                    l0 = control.l0_of()
                    pad, inset = run.press.heights(control.pad_of())
                    stats = run.stepper.step_one(l0, pad, mean_valence, inset)
                    mean_valence = 2.0 * stats.springs / sim.nodes
                    d = control.update(run.stepper.stats).decision(0)
                    if d.kick_sigma > 0:
                        run.stepper.kick(d.kick_sigma, d.kick_seed)
                    states = [name for name in ("before_compression", "after_compression") if name in d.events]
                    sampled = it % every == 0 or control.done_of()
                    saving = checkpoint is not None and checkpoint.every > 0 and it % checkpoint.every == 0
                    if states or sampled or saving or it % checks.every == 0:
                        violation = run.checker.check(pad, inside=bool(states or sampled or saving
                                                                       or it % checks.inside_every == 0))
                        if violation:
                            break
                        last_good = it
                    snap = None
                    for name in states:
                        snap = snap or run.snapshot(it, stats, l0, pad, inset)
                        result.states[name] = snap
                        result.fill[name] = run.fill(snap.lattice)
                        for r in recorders:
                            r.state(name, snap)
                    if sampled:
                        last = snap or run.snapshot(it, stats, l0, pad, inset)
                        _sample(result, recorders, last)
                    if saving:
                        _checkpoint(run, recorders, checkpoint, it, mean_valence, time.perf_counter() - t0, "periodic")
                    if progress is not None and (it % progress_every == 0 or control.done_of()):
                        control.sync_to()
                        progress(it, run.ctrl, stats)
                    if watch is not None and watch.due():
                        control.sync_to()
                        watch.tick(it, run.ctrl, stats, l0, pad, inset, run.state.positions32,
                                   run.stepper.springs_of_one, lambda: stop.signal_name)
                    if stop.signal_name and not control.done_of():  # (the last iteration done: the run is whole)
                        result.interrupted, result.interrupted_by = True, stop.signal_name
                        break
            finally:
                run.control.sync_to()  # the Controller holds the state the loop reached
                stop.hold()  # the closing files are written whole: a signal from here on is noted, never raised
        except KeyboardInterrupt:
            result.interrupted, result.interrupted_by, torn = True, "KeyboardInterrupt", True
        if violation is None and stats is not None and last_good != it:
            violation = run.checker.check(pad, inside=True)
            last_good = it if violation is None else last_good
        if violation is None and checkpoint is not None and not torn and not run.ctrl.done and it > run.iteration:
            # before the closing sample below: that one is off the --every schedule, a resumed run must not log it
            if (result.interrupted and checkpoint.on_interrupt) or (not result.interrupted and checkpoint.at_end):
                _checkpoint(run, recorders, checkpoint, it, mean_valence, time.perf_counter() - t0,
                            "interrupt" if result.interrupted else "end")
        if violation is None and stats is not None and (last is None or last.iteration != it):
            last = run.snapshot(it, stats, run.ctrl.l0, *run.press.heights(run.ctrl.pad))
            _sample(result, recorders, last)
        result.iterations = it
        result.converged = run.ctrl.done and violation is None
        if last is not None and violation is None:
            result.fill["final"] = run.fill(last.lattice)
            result.unfilled = fill_verdict(result.fill["final"], p.fill) if run.ctrl.done else []
            result.converged = result.converged and not (p.fill.gate and result.unfilled)
        result.phase = run.ctrl.phase.value
        result.compressions = run.ctrl.compressions
        result.final = last
        result.counters = run.ctrl.counters.as_dict()
        result.spring_buffer_regrowths = run.state.regrowths
        result.stepping = "graphs" if run.stepper.graph else "launches"
        result.wall_time_s = time.perf_counter() - t0
        result.invariants = {**run.checker.counts.as_dict(), "check_every": checks.every,
                             "inside_every": checks.inside_every, "tolerance": run.checker.tolerance}
        if violation is not None:
            result.fault = _fault(violation, it, phase, last_good, last, checks, result)
        elif run.ctrl.done and last is not None:
            result.bracing, result.braced = brace_final(scene, last, str(dev))
            if result.braced is not None:
                for r in recorders:
                    r.state("braced", result.braced)
        for r in recorders:
            r.end(result)
    result.late_signal = stop.held[0] if stop.held else ("" if result.interrupted else stop.signal_name)
    if result.fault:
        raise InvariantError(result.fault["message"], result, result.fault)
    return result


class _Run:
    """The objects of one run: device state, stepper, controller, checker and the Result being built."""

    def __init__(self, scene: Scene, device, envelope, saved: ck.Checkpoint | None, graph: bool | None = None):
        p, sim = scene.params, scene.params.simulation
        self.scene, self.envelope = scene, envelope
        scale = run_scale(p, envelope.volume)
        rng = np.random.default_rng(sim.seed)
        capacity = int(np.ceil(sim.edge_capacity_per_node * sim.nodes))
        if saved is None:
            positions = sample_inside(envelope, sim.nodes, rng, device, sim.winding_accuracy, sim.sign_mode)
            self.state = LatticeState(positions, device, edge_capacity=capacity)
        else:  # the saved arrays replace every array, in slot order, before the stepper records its launches
            self.state = LatticeState(saved.state_arrays["x"], device, edge_capacity=capacity)
            ck.check_shapes(saved, self.state)  # before any saved array reaches a kernel
            ck.restore_state(self.state, saved.state_arrays, saved.state_plain)
        constants = StepConstants.of(sim, scale.spacing)
        band = (p.controller.valence_min, p.controller.valence_max)
        self.stepper = Stepper.one(self.state, envelope, constants, band, verlet_skin=sim.verlet_skin,
                                   reorder_every=sim.reorder_every, graph=graph)
        self.press = plan_press(envelope, p.compression, device=device)
        self.ctrl = Controller(p.controller, p.compression, scale, pad_top=self.press.top,
                               pad_bottom=self.press.bottom, key=stream_key(sim.seed))
        self.checker = InvariantChecker(self.state, envelope, scale.L, sim.winding_accuracy)
        self._meter = FillMeter(envelope, p.fill, self.state.device)
        self.fill = self._meter.measure
        """The fill measures of a lattice in this run's envelope (:meth:`FillMeter.measure`)."""
        self.result = Result(scene.name, sim.nodes, sim.seed, str(device), scale, press=self.press)
        self.iteration, self.mean_valence = 0, 0.0
        if saved is not None:
            ck.restore_stepper(self.stepper, saved.stepper_plain)
            ck.restore_controller(self.ctrl, saved.controller)
            self.iteration, self.mean_valence = saved.iteration, saved.mean_valence
            self.result.resumed_from = saved.iteration
            self.result.log = list(saved.log)
            for name, snap in saved.snapshots.items():
                self.result.states[name] = Snapshot(int(snap["iteration"]), snap["phase"], float(snap["l0"]),
                                                    float(snap["pad_height"]),
                                                    Lattice(snap["positions"], snap["edges"], envelope),
                                                    float(snap["max_speed"]), float(snap.get("inset", 0.0)))
                self.result.fill[name] = self.fill(self.result.states[name].lattice)
        self.control = DeviceControl([self.ctrl], device, fill_probe=(lambda _w: self.fills()) if p.fill.gate else None)
        """The controller on the device (a batch of one world); ``ctrl`` holds its state when synced."""

    def fills(self) -> bool:
        """The controller's ``fill_probe``: whether the lattice now fills the envelope (:meth:`FillMeter.fills`)."""
        return self._meter.fills(self.state.positions(), self.stepper.springs_of_one())

    def snapshot(self, it: int, stats, l0: float, pad: float, inset: float = 0.0) -> Snapshot:
        """The lattice now (positions after the move, springs of this iteration), on the host."""
        lat = Lattice(self.state.positions(), self.stepper.springs_of_one(), self.envelope)
        self.checker.springs(stats.springs, lat.n_edges)
        return Snapshot(it, self.control.phase_of().value, l0, pad, lat, stats.max_speed, inset)

    def save(self, policy: CheckpointPolicy, it: int, mean_valence: float, wall: float, reason: str) -> None:
        """Write the full state at the end of iteration ``it`` (atomically)."""
        self.control.sync_to()
        arrays, plain = ck.capture_state(self.state)
        snapshots = {name: {"iteration": s.iteration, "phase": s.phase, "l0": s.l0, "pad_height": s.pad_height,
                            "inset": s.inset,
                            "max_speed": s.max_speed, "positions": s.lattice.positions, "edges": s.lattice.edges}
                     for name, s in self.result.states.items()}
        sim = self.scene.params.simulation
        data = ck.Checkpoint(
            iteration=it, mean_valence=mean_valence, state_arrays=arrays, state_plain=plain,
            stepper_plain=ck.capture_stepper(self.stepper), controller=ck.capture_controller(self.ctrl),
            log=self.result.log, snapshots=snapshots, wall_time_s=wall, scene=self.scene.name,
            params=self.scene.params.to_dict(), envelope_digest=ck.envelope_digest(self.envelope), nodes=sim.nodes,
            seed=sim.seed, device=self.result.device, reason=reason,
            outputs={k: str(v) for k, v in policy.outputs.items()}, run_id=self.result.run_id)
        ck.write_checkpoint(policy.path, data)
        self.result.checkpoint, self.result.checkpoint_iteration = str(policy.path), it


def _checkpoint(run: _Run, recorders: Sequence[Recorder], policy: CheckpointPolicy, it: int, mean_valence: float,
                wall: float, reason: str) -> None:
    """The recorders' files on disk catch up first (``save()``: the USD is never behind a checkpoint, so a resume
    after a hard kill finds every sample), then the checkpoint; one that cannot be written is noted in the result,
    warned about once, and the run goes on (the previous checkpoint stays)."""
    for r in recorders:
        if callable(getattr(r, "save", None)):
            r.save()
    try:
        run.save(policy, it, mean_valence, wall, reason)
    except OSError as exc:
        from warp_lattice.files import os_error_words

        failed = run.result.write_failures.get("checkpoint")
        kept = (f"{run.result.checkpoint!r} holds iteration {run.result.checkpoint_iteration:,}"
                if run.result.checkpoint else "no checkpoint of this run is on disk")
        run.result.write_failures["checkpoint"] = {
            "path": str(policy.path), "error": os_error_words(exc), "iteration": it,
            "saved_iteration": run.result.checkpoint_iteration or None,
            "message": f"checkpoint {str(policy.path)!r} could not be written at iteration {it:,}: "
                       f"{os_error_words(exc)} ({kept})"}
        if failed is None:
            import warnings

            warnings.warn(run.result.write_failures["checkpoint"]["message"] + "; the run goes on", stacklevel=2)


def brace_final(scene: Scene, last: Snapshot, device: str) -> tuple[dict, Snapshot | None]:
    """The report's ``bracing`` and the braced final lattice (:func:`~warp_lattice.analysis.bracing.brace_state`)."""
    from warp_lattice.analysis.bracing import brace_state

    bracing, lattice = brace_state(last.lattice, scene.params, device)
    return bracing, (None if lattice is None else dataclasses.replace(last, phase="braced", lattice=lattice))


def _load_resume(resume, scene: Scene) -> ck.Checkpoint | None:
    if resume is None:
        return None
    saved = resume if isinstance(resume, ck.Checkpoint) else ck.read_checkpoint(resume)
    ck.check_resumable(saved, scene, "" if isinstance(resume, ck.Checkpoint) else resume)
    return saved


def _fault(v: Violation, it: int, phase: str, last_good: int, last: Snapshot | None, checks: Checks,
           result: Result) -> dict:
    """The report's ``fault`` entry and the one-line message of the InvariantError."""
    kept = f"the outputs end with the sample of iteration {last.iteration}" if last else "no sample was kept"
    saved = (f"; checkpoint {result.checkpoint!r} (iteration {result.checkpoint_iteration}) resumes the last good "
             "state" if result.checkpoint else "")
    message = (f"run stopped at iteration {it} (phase {phase}): {v.detail}; the last good check was at iteration "
               f"{last_good} (finite every {checks.every}, inside every {checks.inside_every} iterations); "
               f"{kept}{saved}")
    return {"kind": v.kind, "iteration": it, "phase": phase, "nodes": v.nodes, "first_node": v.first,
            "excess": v.excess, "last_good_iteration": last_good, "last_sample_iteration": last.iteration if last
            else None, "checkpoint": result.checkpoint or None, "message": message}


def _sample(result: Result, recorders: Sequence[Recorder], snap: Snapshot) -> None:
    result.log.append(snap.measurements())
    for r in recorders:
        r.sample(snap)
