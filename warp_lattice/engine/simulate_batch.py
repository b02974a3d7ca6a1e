"""Many runs in one loop: B scenes stepped by the same launches (:mod:`warp_lattice.engine.stepper`).

Each world keeps its own controller, phase, compression count and iteration limit and stops moving
when it is done, while the others go on. A world's result equals :func:`~warp_lattice.engine.simulate.simulate`
of its scene on the same device (positions, springs, iterations, every logged measurement), so a
batch is only a faster way to run many scenes.

What the batch loop does not do that ``simulate`` does: checkpoints and resume (a batch is the unit
that is redone), the inside-the-envelope runtime check and recorders. Positions and velocities are
checked for NaN/Inf every ``check_every`` iterations and before every sample; a world that fails
stops with ``fault`` set (the others go on), and no exception is raised. Two fields are the batch's,
not the world's: ``spring_buffer_regrowths`` (one shared buffer) and ``invariants`` (left empty).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from warp_lattice.analysis.fill import FillMeter, fill_verdict
from warp_lattice.engine.checkpoint import envelope_digest
from warp_lattice.engine.compression import plan_press
from warp_lattice.engine.control import PHASES, DeviceControl
from warp_lattice.engine.controller import Controller
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.interrupts import StopOnSignals
from warp_lattice.engine.iteration import StepConstants, sample_inside
from warp_lattice.engine.simulate import Result, Snapshot, brace_final
from warp_lattice.engine.stepper import Stepper, WorldSpec
from warp_lattice.errors import ParamError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.memory import check_batch_memory, estimate
from warp_lattice.scene.registry import Scene
from warp_lattice.scene.scale import run_scale
from warp_lattice.scene.validate import preflight

ResultFn = Callable[[int, Result], None]
"""Called with (world index, its Result) as soon as a world ends (done, its iteration limit, or a fault); its
``wall_time_s`` is then the time since the batch started."""


def batchable(scenes: Sequence[Scene]) -> bool:
    """Whether these scenes can be worlds of one batch: one skin, one reorder interval, one inside test (the
    parameters the launches share)."""
    sims = [s.params.simulation for s in scenes]
    return bool(sims) and len({(m.verlet_skin, m.reorder_every, m.winding_accuracy, m.sign_mode) for m in sims}) == 1


def simulate_batch(
    scenes: Sequence[Scene],
    device: str = "cpu",
    *,
    on_result: ResultFn | None = None,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 1000,
    check_every: int = 100,
    handle_signals: bool = True,
) -> list[Result]:
    """Run every scene to the end of its last compression (or its ``max_iterations``), all in lock-step.

    ``progress(iteration, worlds still running)`` is called every ``progress_every`` iterations. In the
    returned results ``wall_time_s`` is each world's share of the batch's wall time, in proportion to
    its node-iterations (the shares sum to the batch's wall time).
    SIGINT/SIGTERM end the loop after the iteration in progress: unfinished worlds come back with
    ``interrupted`` set and their last sample.
    """
    if not scenes:
        raise ParamError("simulate_batch needs at least one scene")
    t0 = time.perf_counter()
    envelopes: dict[str, object] = {}
    envelopes_used: list = []
    dev = None
    specs, ctrls, results = [], [], []
    presses: dict = {}
    for scene in scenes:  # every check before anything is allocated
        d, env = preflight(scene, device)
        if dev is not None and d != dev:
            raise ParamError("every scene of a batch runs on one device")
        dev = d
        envelopes_used.append(envelopes.setdefault(envelope_digest(env), env))
    check_batch_memory([(estimate(s.params, fill_of(envelopes_used[k])), s.params.simulation.nodes)
                        for k, s in enumerate(scenes)], dev)
    for scene, env in zip(scenes, envelopes_used, strict=True):
        d = dev
        p, sim = scene.params, scene.params.simulation
        scale = run_scale(p, env.volume)
        rng = np.random.default_rng(sim.seed)
        positions = sample_inside(env, sim.nodes, rng, d, sim.winding_accuracy, sim.sign_mode)
        specs.append(WorldSpec(positions, env, StepConstants.of(sim, scale.spacing),
                               (p.controller.valence_min, p.controller.valence_max)))
        press = presses.setdefault((id(env), p.compression), plan_press(env, p.compression, device=d))
        ctrls.append(Controller(p.controller, p.compression, scale, pad_top=press.top, pad_bottom=press.bottom,
                                key=stream_key(sim.seed)))
        results.append(Result(scene.name, sim.nodes, sim.seed, str(d), scale, press=press))
    skins = {s.params.simulation.verlet_skin for s in scenes}
    reorders = {s.params.simulation.reorder_every for s in scenes}
    if len(skins) > 1 or len(reorders) > 1:
        raise ParamError("the scenes of a batch must share simulation.verlet_skin and simulation.reorder_every")
    capacity = int(sum(np.ceil(s.params.simulation.edge_capacity_per_node * s.params.simulation.nodes)
                       for s in scenes))
    stepper = Stepper(specs, dev, capacity, verlet_skin=skins.pop(), reorder_every=reorders.pop())
    b = len(scenes)
    contract = np.array([r.press.mode == "contract" for r in results])
    ceiling = np.array([r.press.ceiling for r in results])
    rest = np.array([r.press.top for r in results])
    meters: dict = {}

    def heights(pad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per world, the pad's height and the envelope's inset (``Press.heights``)."""
        return np.where(contract, ceiling, pad), np.where(contract, np.maximum(rest - pad, 0.0), 0.0)

    def meter(w: int) -> FillMeter:
        """World w's fill measures (one meter, and one draw of sample points, per envelope and [fill] section)."""
        key = (id(specs[w].envelope), scenes[w].params.fill)
        if key not in meters:
            meters[key] = FillMeter(specs[w].envelope, scenes[w].params.fill, dev)
        return meters[key]

    def fill(w: int, lattice: Lattice) -> dict:
        return meter(w).measure(lattice)

    def fills(w: int) -> bool:
        """The controller's fill probe for world ``w`` (as ``simulate``'s)."""
        return meter(w).fills(stepper.positions()[w], stepper.springs_now()[w])

    batch = DeviceControl(ctrls, dev, fill_probe=fills if any(s.params.fill.gate for s in scenes) else None)
    nodes = np.array([s.params.simulation.nodes for s in scenes], dtype=np.int64)
    every = np.array([s.params.output.every for s in scenes], dtype=np.int64)
    limit = np.array([s.params.simulation.max_iterations for s in scenes], dtype=np.int64)
    mean_valence = np.zeros(b)
    running = np.ones(b, dtype=bool)
    iterations = np.zeros(b, dtype=np.int64)
    last_snap: list[Snapshot | None] = [None] * b
    it = 0

    def finish(w: int, _stats) -> None:
        running[w] = False
        stepper.finish(w)
        r = results[w]
        c = ctrls[w]
        r.iterations = int(iterations[w])
        r.converged = c.done and r.fault is None
        if last_snap[w] is not None and r.fault is None:
            r.fill["final"] = fill(w, last_snap[w].lattice)
            r.unfilled = fill_verdict(r.fill["final"], scenes[w].params.fill) if c.done else []
            r.converged = r.converged and not (scenes[w].params.fill.gate and r.unfilled)
        r.phase, r.compressions = c.phase.value, c.compressions
        r.final = last_snap[w]
        if c.done and r.fault is None and r.final is not None:
            r.bracing, r.braced = brace_final(scenes[w], r.final, str(dev))
        r.counters = c.counters.as_dict()
        r.spring_buffer_regrowths = stepper.state.regrowths
        r.stepping = "graphs" if stepper.graph else "launches"
        r.wall_time_s = time.perf_counter() - t0
        if on_result is not None:
            on_result(w, r)

    def fault(w: int, phase: str) -> None:
        results[w].fault = {"kind": "non_finite", "iteration": it, "phase": phase,
                            "message": f"world {w} ({scenes[w].name}, {nodes[w]} nodes, seed "
                                       f"{scenes[w].params.simulation.seed}): non-finite positions or "
                                       f"velocities at iteration {it}"}
        finish(w, None)

    def closing_samples(worlds_: np.ndarray) -> None:
        """A last sample off the ``every`` schedule, with the l0 and pad the controller left (as ``simulate``)."""
        worlds_ = [w for w in worlds_ if last_snap[w] is None or last_snap[w].iteration != it]
        if not worlds_:
            return
        xs, es = stepper.positions(), stepper.springs_now()
        phases, l0_now = _phase_names(batch), batch.l0
        pad_now, inset_now = heights(batch.pad)
        for w in worlds_:
            lat = Lattice(xs[w], es[w], specs[w].envelope)
            snap = Snapshot(it, phases[w], float(l0_now[w]), float(pad_now[w]), lat, float(stepper.last.max_speed[w]),
                            float(inset_now[w]))
            results[w].log.append(snap.measurements())
            last_snap[w] = snap

    with StopOnSignals(handle_signals) as stop:
        try:
            while running.any():
                it += 1
                act = running.copy()
                l0 = batch.l0.copy()
                pad, inset = heights(batch.pad)
                phase_before = batch.phase  # codes; named only for a fault
                stats = stepper.step(l0, pad, mean_valence, inset)
                iterations[act] = it
                mean_valence = np.where(act, 2.0 * stats.springs / nodes, mean_valence)
                d = batch.update(stepper.stats)
                if np.any(d.kick_sigma[act] > 0):
                    stepper.kick(np.where(act, d.kick_sigma, 0.0), np.where(act, d.kick_seed, 0))
                states: dict[int, list[str]] = {}
                for w, event in d.events:
                    if act[w] and event in ("before_compression", "after_compression"):
                        states.setdefault(w, []).append(event)
                done = act & batch.done
                sampled = act & ((it % every == 0) | done)
                at_limit = act & ~done & (iterations >= limit)
                want = sorted(set(states) | set(np.flatnonzero(sampled)))
                faulty = set()
                if it % check_every == 0 or want or at_limit.any() or stop.signal_name:
                    faulty = _non_finite(stepper, act)
                want = [w for w in want if w not in faulty]
                if want:
                    xs, es = stepper.positions(), stepper.springs_now()
                    phases = _phase_names(batch)
                    for w in want:
                        lat = Lattice(xs[w], es[w], specs[w].envelope)
                        snap = Snapshot(it, phases[w], float(l0[w]), float(pad[w]), lat, float(stats.max_speed[w]),
                                        float(inset[w]))
                        for name in states.get(w, []):
                            results[w].states[name] = snap
                            results[w].fill[name] = fill(w, lat)
                        if sampled[w]:
                            results[w].log.append(snap.measurements())
                            last_snap[w] = snap
                if faulty or done.any() or at_limit.any() or stop.signal_name:
                    batch.sync_to()
                for w in faulty:
                    fault(w, _PHASE_NAMES[phase_before[w]])
                closing_samples(np.flatnonzero(running & at_limit))
                for w in np.flatnonzero(running & (done | at_limit)):
                    finish(w, stats)
                if progress is not None and it % progress_every == 0:
                    progress(it, int(running.sum()))
                if stop.signal_name and running.any():
                    ends = np.flatnonzero(running)
                    closing_samples(ends)
                    for w in ends:
                        results[w].interrupted, results[w].interrupted_by = True, stop.signal_name
                        finish(w, stats)
        except KeyboardInterrupt:  # mid-iteration: the state may be torn, keep each world's last sample
            batch.sync_to()
            for w in np.flatnonzero(running):
                results[w].interrupted, results[w].interrupted_by = True, "KeyboardInterrupt"
                finish(w, None)
    wall = time.perf_counter() - t0
    work = nodes * iterations
    for w, r in enumerate(results):  # shares of the batch's wall time, in proportion to node-iterations
        r.wall_time_s = wall * float(work[w]) / max(float(work.sum()), 1.0)
    return results


_PHASE_NAMES = tuple(p.value for p in PHASES)


def fill_of(envelope) -> float:
    """The share of its bounding box the envelope fills (what the memory estimate's sampling term needs)."""
    lo, hi = envelope.bounds
    return float(envelope.volume / max(float(np.prod(np.maximum(hi - lo, 1e-300))), 1e-300))


def _phase_names(batch: DeviceControl) -> list[str]:
    return [_PHASE_NAMES[c] for c in batch.phase.tolist()]


def _non_finite(stepper: Stepper, act: np.ndarray) -> set[int]:
    """Active worlds with a non-finite position or velocity."""
    s = stepper.state
    bad = ~(np.isfinite(s.x.numpy()).all(axis=1) & np.isfinite(s.v.numpy()).all(axis=1))
    if not bad.any():
        return set()
    worlds = np.searchsorted(stepper.start, np.flatnonzero(bad), side="right") - 1
    return {int(w) for w in np.unique(worlds) if act[w]}

