"""The one host loop, for 1..B worlds: iterations -> controllers -> checks -> states, samples, checkpoints -> the
end of each world.

Each world keeps its own controller, phase, iteration limit and sample interval, and ends (done, at its limit, a
failed check, or a signal) while the others go on. An iteration in which nothing is due (no event, no world done, no
schedule reached, no signal) costs the host only the stepper's and the controllers' calls, and a run of them whose
candidate lists need no rebuild runs resident on the device (:mod:`warp_lattice.engine.resident`): one launch and
one read-back for the whole run.

Reliability (see README "Troubleshooting"): the runtime invariants (:mod:`warp_lattice.engine.invariants`) are
checked every ``checks.every`` iterations, the inside test every ``checks.inside_every``, and both before every
state, sample, checkpoint and end. A world that fails one ends with ``fault`` set and its last good sample as its
final state. SIGINT/SIGTERM (:mod:`warp_lattice.engine.interrupts`) finish the iteration and end every world
cleanly; the closing files are written whole.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from warp_lattice.analysis.fill import fill_verdict
from warp_lattice.engine import checkpoint as ck
from warp_lattice.engine.control import PHASES
from warp_lattice.engine.interrupts import StopOnSignals
from warp_lattice.engine.invariants import Violation
from warp_lattice.engine.result import CheckpointPolicy, Checks, Recorder, Result, Snapshot
from warp_lattice.engine.worlds import Worlds
from warp_lattice.kernels.resident import STOP_NAMES
from warp_lattice.scene.registry import Scene

RESIDENT_MAX = 1000
"""The most iterations of one resident run: the host looks for a signal at least this often."""


@dataclass
class LoopOptions:
    """What the loop does beside iterating. Checkpoints and ``watch`` are of a run alone (one world)."""

    recorders: Sequence[Sequence[Recorder]] = ()
    """Per world, its recorders (empty: none)."""
    checks: Checks = Checks()
    checkpoint: CheckpointPolicy | None = None
    progress: Callable[[int], None] | None = None
    """Called with the iteration every ``progress_every`` iterations and when a world ends."""
    progress_every: int = 200
    watch: object = None
    """A :class:`~warp_lattice.view.feed.LiveFeed` (one world)."""
    on_result: Callable[[int, Result], None] | None = None
    """Called with (world, its Result) as soon as the world has ended."""
    handle_signals: bool = True
    resident: bool = True
    """Run the iterations in which nothing is due resident on the device (:mod:`warp_lattice.engine.resident`),
    where the stepper replays graphs and nothing watches the run; the same lattices either way."""
    wall_offset: float = 0.0
    """Wall time already spent (a resumed run's), seconds."""


def run_loop(worlds: Worlds, opts: LoopOptions) -> None:
    """Iterate every world to its end and fill in its :class:`Result` (``worlds.results``)."""
    if (opts.checkpoint is not None or opts.watch is not None) and worlds.b != 1:
        raise ValueError("checkpoints and a watch are of a run alone (one world)")
    recorders = list(opts.recorders) or [()] * worlds.b
    for w, r in enumerate(worlds.results):
        r.run_id = r.run_id or ck.new_run_id()
        for rec in recorders[w]:
            rec.begin(worlds.scenes[w], r)
    loop = _Loop(worlds, opts, recorders)
    loop.run()


class _Loop:
    def __init__(self, worlds: Worlds, opts: LoopOptions, recorders):
        self.w, self.o, self.recorders = worlds, opts, recorders
        self.read = [any(r.wants_lattices for r in recs) for recs in recorders]
        """Per world, whether a recorder reads its samples' lattices (if none does, they stay on the device)."""
        self.t0 = time.perf_counter() - opts.wall_offset
        self.it = worlds.start_iteration
        self.violations: dict[int, Violation] = {}
        self.torn = False

    def periods(self) -> list[int]:
        w, o = self.w, self.o
        out = [o.checks.every, *w.every[w.running].tolist()]
        if o.checkpoint is not None and o.checkpoint.every > 0:
            out.append(o.checkpoint.every)
        if o.progress is not None:
            out.append(o.progress_every)
        return out

    def next_due(self) -> int:
        """The first iteration after this one at which a schedule (a period or a limit) is reached."""
        w, it = self.w, self.it
        due = min(((it // p) + 1) * p for p in self.periods())
        if w.running.any():
            due = min(due, int(w.limit[w.running].min()))
        return due

    def run(self) -> None:
        w, o = self.w, self.o
        with StopOnSignals(o.handle_signals) as stop:
            self.stop = stop
            ending: list[int] = []
            if stop.signal_name:  # it came while the run started up: stop before the first iteration
                ending = self._interrupt(stop.signal_name)
            try:
                try:
                    if not ending:
                        ending = self._iterate()
                finally:
                    w.control.sync_to()  # the Controllers hold the state the loop reached
                    stop.hold()  # the closing files are written whole: a signal from here on is noted, never raised
            except KeyboardInterrupt:  # mid-iteration: no checkpoint of a torn state
                self.torn = True
                ending = self._interrupt("KeyboardInterrupt")
            ending += [k for k in np.flatnonzero(w.running).tolist() if k not in ending]
            self._finish(ending)
        late = stop.held[0] if stop.held else ""
        for r in w.results:
            r.late_signal = late or ("" if r.interrupted else stop.signal_name)

    def _iterate(self) -> list[int]:
        """Iterations until the last world ends; the worlds ending at the last one (finished by the caller, with
        the signals held)."""
        w, stop, watch = self.w, self.stop, self.o.watch
        resident = self.o.resident and watch is None
        due = self.next_due()
        while w.running.any():
            last = (w.run_resident(self.it, min(due, self.it + RESIDENT_MAX))
                    if resident and due - self.it > 1 and w.resident_ready() else None)
            if last is None:
                self.it += 1
                w.step(self.it)
            else:
                self.it = last
            watching = watch is not None and watch.due()
            if self.it < due and not w.events and not stop.signal_name and not w.any_done() and not watching:
                continue
            ending = self._handle(watching)
            if not any(w.running[k] for k in range(w.b) if k not in ending):
                return ending
            self._finish(ending)
            due = self.next_due()
        return []

    def _handle(self, watching: bool) -> list[int]:
        """Everything due at this iteration; the worlds that end with it."""
        w, o, it, b = self.w, self.o, self.it, self.w.b
        c = o.checks
        act = w.running.copy()
        done = act & w.control.done
        states: dict[int, list[str]] = {}
        for k, event in w.events:
            if act[k] and event in ("before_compression", "after_compression"):
                states.setdefault(k, []).append(event)
        sampled = act & ((it % w.every == 0) | done)
        saving = o.checkpoint is not None and o.checkpoint.every > 0 and it % o.checkpoint.every == 0
        at_limit = act & ~done & (w.iterations >= w.limit)
        ends = done | at_limit | (act if self.stop.signal_name else False)
        want = sampled | ends | (act if saving else False)
        for k in states:
            want[k] = True
        finite = np.flatnonzero(act & (want | (it % c.every == 0))).tolist()
        inside = [k for k in finite if want[k] or it % c.inside_every == 0]
        bad = w.checker.check_worlds(finite, inside, w.pad) if finite else {}
        for k in finite:
            if k not in bad:
                w.last_good[k] = it
        self.violations.update(bad)
        full = [k for k in range(b) if k not in bad and (k in states or (sampled[k] and (ends[k] or self.read[k])))]
        snaps = w.snapshots(full, rows=[k for k in full if sampled[k]])
        snaps.update(w.light_snapshots([k for k in range(b) if k not in bad and sampled[k] and k not in full]))
        for k, names in states.items():
            if k in bad:
                continue
            r = w.results[k]
            for name in names:
                r.states[name] = snaps[k]
                r.fill[name] = w.fill(k, snaps[k].lattice, now=True)
                for rec in self.recorders[k]:
                    rec.state(name, snaps[k])
        for k in np.flatnonzero(done).tolist():
            if k not in bad:
                self._keep_before(k, snaps)
        for k in np.flatnonzero(sampled).tolist():
            if k not in bad:
                w.last_sample[k] = snaps[k]
                _sample(w.results[k], self.recorders[k], snaps[k])
        if saving and 0 not in bad:
            self._checkpoint("periodic")
        if o.progress is not None and (it % o.progress_every == 0 or ends.any() or bad):
            o.progress(it)
        if watching and 0 not in bad:
            w.control.sync_to()
            stop = self.stop
            o.watch.tick(it, w.controllers[0], w.stats_of(0), float(w.l0[0]), float(w.pad[0]), float(w.inset[0]),
                         w.state.positions32, w.stepper.springs_of_one, lambda: stop.signal_name)
        ending = set(bad) | set(np.flatnonzero(done | at_limit).tolist())
        if self.stop.signal_name:  # (a world done at this iteration is whole: it ends as done)
            ending |= set(self._interrupt(self.stop.signal_name))
        return sorted(ending)

    def _keep_before(self, k: int, snaps: dict[int, Snapshot]) -> None:
        """Failure mode 10 (``fill.keep_before``): world k, done at this iteration, ends with its lattice before the
        compressions where the lattice after them fails a ``[fill]`` threshold and the one before passes every one;
        its last sample (``snaps[k]``) becomes that lattice at this iteration (the after state stays as measured)."""
        w = self.w
        r, p = w.results[k], w.scenes[k].params.fill
        before, now = r.states.get("before_compression"), snaps[k]
        if not (p.gate and p.keep_before) or before is None or "after_compression" not in r.states:
            return
        why = fill_verdict(r.fill["after_compression"], p)
        if not why or fill_verdict(r.fill["before_compression"], p):
            return
        r.kept = {"state": "before_compression", "why": why}
        snaps[k] = replace(before, iteration=now.iteration, phase=now.phase, pad_height=now.pad_height,
                           inset=now.inset, kept_state="before_compression")

    def _interrupt(self, name: str) -> list[int]:
        """Every running world not done (nor failed) ends as interrupted by ``name``, checked once more where its
        last check is older than its last iteration."""
        w = self.w
        out = [k for k in np.flatnonzero(w.running).tolist() if k not in self.violations and not w.control.done_of(k)]
        for k in out:
            w.results[k].interrupted, w.results[k].interrupted_by = True, name
        check = [k for k in out if w.stepped[k] and w.last_good[k] != w.iterations[k]]
        bad = w.checker.check_worlds(check, check, w.pad) if check else {}
        for k in check:
            if k not in bad:
                w.last_good[k] = w.iterations[k]
        self.violations.update(bad)
        return out

    # -- the end of a world -------------------------------------------------------------------------
    def _finish(self, worlds: Sequence[int]) -> None:
        if not worlds:
            return
        w, o = self.w, self.o
        w.control.sync_to()
        for k in worlds:
            w.running[k] = False
        closing = [k for k in worlds if k not in self.violations and w.stepped[k]
                   and (w.last_sample[k] is None or w.last_sample[k].iteration != w.iterations[k])]
        if o.checkpoint is not None and 0 in worlds and 0 not in self.violations and not self.torn:
            r, ctrl = w.results[0], w.controllers[0]
            # before the closing sample below: that one is off the --every schedule, a resumed run must not log it
            if not ctrl.done and self.it > w.start_iteration and (
                    (r.interrupted and o.checkpoint.on_interrupt) or (not r.interrupted and o.checkpoint.at_end)):
                self._checkpoint("interrupt" if r.interrupted else "end")
        for k, snap in w.snapshots(closing, after_update=True, rows=closing).items():
            w.last_sample[k] = snap
            _sample(w.results[k], self.recorders[k], snap)
        for k in worlds:
            if w.running.any():  # the others go on: this world stops moving (its springs are no longer built)
                w.stepper.finish(k)
            self._close(k)

    def _close(self, k: int) -> None:
        w, o = self.w, self.o
        r, ctrl, scene, last = w.results[k], w.controllers[k], w.scenes[k], w.sample_with_lattice(k)
        fault = self.violations.get(k)
        r.iterations = int(w.iterations[k])
        r.converged = ctrl.done and fault is None
        if last is not None and fault is None:
            # the final lattice is mostly a state already measured (after_compression, or the one rule 10 kept)
            same = next((name for name, s in r.states.items() if s.lattice is last.lattice and name in r.fill), None)
            r.fill["final"] = dict(r.fill[same]) if same else w.fill(k, last.lattice)
            r.unfilled = fill_verdict(r.fill["final"], scene.params.fill) if ctrl.done else []
            r.converged = r.converged and not (scene.params.fill.gate and r.unfilled)
        r.phase, r.compressions = ctrl.phase.value, ctrl.compressions
        r.final = last
        r.counters = ctrl.counters.as_dict()
        r.spring_buffer_regrowths = w.state.regrowths
        r.stepping = "graphs" if w.stepper.graph else "launches"
        r.resident_iterations = int(w.resident_iterations[k])
        r.resident_stops = dict(zip(STOP_NAMES, (int(c) for c in w.resident_stops), strict=True))
        r.list_builds = int(w.stepper.list_builds)
        r.wall_time_s = time.perf_counter() - self.t0
        r.invariants = {**w.checker.world_counts[k].as_dict(), "check_every": o.checks.every,
                        "inside_every": o.checks.inside_every, "tolerance": float(w.checker.tolerances[k])}
        if fault is not None:
            r.fault = _fault(fault, int(w.iterations[k]), PHASES[int(w.phase_before[k])].value,
                             int(w.last_good[k]), last, o.checks, r, k if w.b > 1 else None, scene)
        elif ctrl.done and last is not None and scene.params.structure.rigidity_check:
            r.bracing, r.braced = brace_final(scene, last, str(w.device))
            if r.braced is not None:
                for rec in self.recorders[k]:
                    rec.state("braced", r.braced)
        for rec in self.recorders[k]:
            rec.end(r)
        if o.on_result is not None:
            o.on_result(k, r)

    def _checkpoint(self, reason: str) -> None:
        """The recorders' files on disk catch up first (``save()``: the USD is never behind a checkpoint, so a resume
        after a hard kill finds every sample), then the checkpoint; one that cannot be written is noted in the
        result, warned about once, and the run goes on (the previous checkpoint stays)."""
        w, policy, it = self.w, self.o.checkpoint, self.it
        result = w.results[0]
        for rec in self.recorders[0]:
            if callable(getattr(rec, "save", None)):
                rec.save()
        try:
            save_checkpoint(w, policy, it, time.perf_counter() - self.t0, reason)
        except OSError as exc:
            from warp_lattice.files import os_error_words

            failed = result.write_failures.get("checkpoint")
            kept = (f"{result.checkpoint!r} holds iteration {result.checkpoint_iteration:,}"
                    if result.checkpoint else "no checkpoint of this run is on disk")
            result.write_failures["checkpoint"] = {
                "path": str(policy.path), "error": os_error_words(exc), "iteration": it,
                "saved_iteration": result.checkpoint_iteration or None,
                "message": f"checkpoint {str(policy.path)!r} could not be written at iteration {it:,}: "
                           f"{os_error_words(exc)} ({kept})"}
            if failed is None:
                warnings.warn(result.write_failures["checkpoint"]["message"] + "; the run goes on", stacklevel=2)


def save_checkpoint(w: Worlds, policy: CheckpointPolicy, it: int, wall: float, reason: str) -> None:
    """Write the full state of a run alone at the end of iteration ``it`` (atomically)."""
    w.control.sync_to()
    result, scene = w.results[0], w.scenes[0]
    arrays, plain = ck.capture_state(w.state)
    snapshots = {name: {"iteration": s.iteration, "phase": s.phase, "l0": s.l0, "pad_height": s.pad_height,
                        "inset": s.inset, "max_speed": s.max_speed, "positions": s.lattice.positions,
                        "edges": s.lattice.edges}
                 for name, s in result.states.items()}
    sim = scene.params.simulation
    data = ck.Checkpoint(
        iteration=it, mean_valence=float(w.mean_valence[0]), state_arrays=arrays, state_plain=plain,
        stepper_plain=ck.capture_stepper(w.stepper), controller=ck.capture_controller(w.controllers[0]),
        log=result.log, snapshots=snapshots, wall_time_s=wall, scene=scene.name, params=scene.params.to_dict(),
        envelope_digest=ck.envelope_digest(w.envelopes[0]), nodes=sim.nodes, seed=sim.seed, device=result.device,
        reason=reason, outputs={k: str(v) for k, v in policy.outputs.items()}, run_id=result.run_id)
    ck.write_checkpoint(policy.path, data)
    result.checkpoint, result.checkpoint_iteration = str(policy.path), it


def brace_final(scene: Scene, last: Snapshot, device: str) -> tuple[dict, Snapshot | None]:
    """The report's ``bracing`` and the braced final lattice (:func:`~warp_lattice.analysis.bracing.brace_state`)."""
    from warp_lattice.analysis.bracing import brace_state

    bracing, lattice = brace_state(last.lattice, scene.params, device)
    return bracing, (None if lattice is None else replace(last, phase="braced", lattice=lattice))


def _fault(v: Violation, it: int, phase: str, last_good: int, last: Snapshot | None, checks: Checks,
           result: Result, world: int | None, scene: Scene) -> dict:
    """The report's ``fault`` entry and its one-line message (of the InvariantError of a run alone)."""
    kept = f"the outputs end with the sample of iteration {last.iteration}" if last else "no sample was kept"
    saved = (f"; checkpoint {result.checkpoint!r} (iteration {result.checkpoint_iteration}) resumes the last good "
             "state" if result.checkpoint else "")
    who = "" if world is None else (f"world {world} ({scene.name}, {result.nodes} nodes, seed {result.seed}): ")
    message = (f"{who}run stopped at iteration {it} (phase {phase}): {v.detail}; the last good check was at "
               f"iteration {last_good} (finite every {checks.every}, inside every {checks.inside_every} iterations); "
               f"{kept}{saved}")
    return {"kind": v.kind, "iteration": it, "phase": phase, "nodes": v.nodes, "first_node": v.first,
            "excess": v.excess, "last_good_iteration": last_good, "last_sample_iteration": last.iteration if last
            else None, "checkpoint": result.checkpoint or None, "message": message}


def _sample(result: Result, recorders: Sequence[Recorder], snap: Snapshot) -> None:
    result.log.append(snap.measurements())
    for r in recorders:
        r.sample(snap)
