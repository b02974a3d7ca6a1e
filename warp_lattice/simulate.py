"""The host loop: initial state -> iterations -> controller -> recorders -> Result."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .analysis.basic import basic_measurements
from .controller import Controller, Phase, Stats
from .devices import resolve_device
from .iteration import StepConstants, Stepper, sample_inside
from .lattice import Lattice
from .scale import Scale, run_scale
from .scene import Scene
from .state import LatticeState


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

    def measurements(self) -> dict:
        return {"iteration": self.iteration, "phase": self.phase, "l0": self.l0, "pad_height": self.pad_height,
                "max_speed": self.max_speed, **basic_measurements(self.lattice)}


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
    wall_time_s: float = 0.0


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
) -> Result:
    """Run a scene to the end of its last compression (or ``max_iterations``).

    Ctrl-C ends the loop cleanly: the result says ``interrupted`` and recorders still
    finish their files.
    """
    device = resolve_device(device)
    p = scene.params
    envelope = scene.envelope
    sim = p.simulation
    scale = run_scale(p, envelope.volume)
    rng = np.random.default_rng(sim.seed)
    positions = sample_inside(envelope, sim.nodes, rng, device, sim.winding_accuracy, sim.sign_mode)
    state = LatticeState(positions, device, edge_capacity=int(np.ceil(sim.edge_capacity_per_node * sim.nodes)))
    stepper = Stepper(state, envelope, StepConstants(sim.c_D, sim.attraction_ratio, sim.damping,
                                                     sim.min_mean_valence, sim.winding_accuracy, scale.spacing,
                                                     sim.sign_mode), force_pass=sim.force_pass,
                      verlet_skin=sim.verlet_skin, reorder_every=sim.reorder_every)
    lo, hi = envelope.bounds
    top, bottom = float(hi[2]), float(lo[2])
    ctrl = Controller(p.controller, p.compression, scale, pad_top=top,
                      pad_bottom=bottom + p.compression.depth * (top - bottom), rng=rng)
    result = Result(scene.name, sim.nodes, sim.seed, str(device), scale)
    every = p.output.every
    for r in recorders:
        r.begin(scene, result)

    def snapshot(it: int, stats, l0: float, pad: float) -> Snapshot:
        lat = Lattice(state.positions(), stepper.springs_now(), envelope)
        return Snapshot(it, ctrl.phase.value, l0, pad, lat, stats.max_speed)

    t0 = time.perf_counter()
    mean_valence = 0.0
    it, stats = 0, None
    last: Snapshot | None = None
    try:
        while it < sim.max_iterations and not ctrl.done:
            it += 1
            l0, pad = ctrl.l0, ctrl.pad
            stats = stepper.step(l0, pad, mean_valence)
            mean_valence = 2.0 * stats.springs / sim.nodes
            d = ctrl.update(Stats(stats.min_valence, stats.max_valence, stats.max_speed))
            if d.kick_sigma > 0:
                stepper.kick(d.kick_sigma, d.kick_seed)
            snap = None
            for name in ("before_compression", "after_compression"):
                if name in d.events:
                    snap = snap or snapshot(it, stats, l0, pad)
                    result.states[name] = snap
                    for r in recorders:
                        r.state(name, snap)
            if it % every == 0 or ctrl.done:
                last = snap or snapshot(it, stats, l0, pad)
                _sample(result, recorders, last)
            if progress is not None and (it % progress_every == 0 or ctrl.done):
                progress(it, ctrl, stats)
    except KeyboardInterrupt:
        result.interrupted = True
    if stats is not None and (last is None or last.iteration != it):
        last = snapshot(it, stats, ctrl.l0, ctrl.pad)
        _sample(result, recorders, last)
    result.iterations = it
    result.converged = ctrl.done
    result.phase = ctrl.phase.value
    result.compressions = ctrl.compressions
    result.final = last
    result.counters = ctrl.counters.as_dict()
    result.spring_buffer_regrowths = state.regrowths
    result.wall_time_s = time.perf_counter() - t0
    for r in recorders:
        r.end(result)
    return result


def _sample(result: Result, recorders: Sequence[Recorder], snap: Snapshot) -> None:
    result.log.append(snap.measurements())
    for r in recorders:
        r.sample(snap)
