"""What a run gives back and who watches it: :class:`Result`, :class:`Snapshot`, :class:`Recorder`, and the loop's
policies (:class:`Checks`, :class:`CheckpointPolicy`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from warp_lattice.analysis.basic import basic_measurements
from warp_lattice.engine.compression import Press
from warp_lattice.engine.controller import Controller, Phase
from warp_lattice.lattice import Lattice
from warp_lattice.scene.registry import Scene
from warp_lattice.scene.scale import Scale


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


DEFAULT_CHECKS = Checks()
"""The checks a run does unless told otherwise."""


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
    lattice: Lattice | None
    """Positions after the move; struts as built this iteration (from the temporary positions). None in a sample
    that no recorder asked to read (:attr:`Recorder.wants_lattices`): its lattice stayed on the device, its
    ``measures`` were summed there."""
    max_speed: float
    inset: float = 0.0
    """How far the envelope was contracted (compression mode "contract"), scene units."""
    kept_state: str = ""
    """The state this lattice is, where the run ended with an earlier one (failure mode 10: "before_compression";
    then ``l0`` and ``max_speed`` are that state's; the log row's ``kept``); empty otherwise."""
    measures: dict | None = None
    """:func:`~warp_lattice.analysis.basic.basic_measurements` of the lattice, where measured on the device (None:
    measured from ``lattice`` when asked)."""

    def measurements(self) -> dict:
        basic = self.measures if self.measures is not None else basic_measurements(self.lattice)
        m = {"iteration": self.iteration, "phase": self.phase, "l0": self.l0, "pad_height": self.pad_height,
             "inset": self.inset, "max_speed": self.max_speed, **basic}
        if self.kept_state:
            m["kept"] = self.kept_state
        return m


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
    resident_iterations: int = 0
    """Of the iterations, those that ran resident on the device (in loops of many, :mod:`warp_lattice.engine.resident`);
    the same lattice as one by one."""
    resident_stops: dict[str, int] = field(default_factory=dict)
    """Why the resident runs of iterations gave the host back (``due``: a sample, check, log row or limit; ``event``:
    a state to record, a fill probe, a kick or a world's end; ``list``: a candidate list to rebuild; ``overflow``: a
    buffer to regrow), counted over the run's worlds together since its start or resume; a run may stop for several
    at once."""
    list_builds: int = 0
    """Candidate-list rebuilds (of any of the run's worlds) since the run's start (a checkpoint carries the count)."""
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
    kept: dict | None = None
    """Failure mode 10 (``fill.keep_before``): ``{"state": "before_compression", "why": [...]}`` where the run ends
    with the lattice before the compressions, ``why`` the thresholds the lattice after them fails; None otherwise."""
    run_id: str = ""
    """This run's identity (kept by a resume): in its checkpoints, its USD's metadata and its report."""
    write_failures: dict[str, dict] = field(default_factory=dict)
    """Outputs of the loop itself (the checkpoint) that could not be written: {path, error, iteration, kept}."""
    bracing: dict | None = None
    """The mechanisms of the final lattice and the struts that braced them (``Bracing.as_dict`` of
    :mod:`warp_lattice.analysis.bracing`; with ``structure.brace = false`` only the check); None when the run did not
    finish its last compression or ``structure.rigidity_check`` is false."""
    braced: Snapshot | None = None
    """The final lattice with its bracing struts (None without bracing): the rigid frame the run ends with."""


class Recorder:
    """Receives snapshots; never steers the loop. Override what you need."""

    wants_lattices: bool = True
    """Whether :meth:`sample` reads the snapshot's lattice. Where no recorder of a run does, a sample's lattice stays
    on the device (the snapshot's ``lattice`` is None) and only its measures come back: a sample of 10^6 nodes then
    costs milliseconds, not a second. The states and the last sample always carry their lattices."""

    def begin(self, scene: Scene, result: Result) -> None: ...

    def sample(self, snapshot: Snapshot) -> None: ...

    def state(self, name: str, snapshot: Snapshot) -> None: ...

    def end(self, result: Result) -> None: ...


ProgressFn = Callable[[int, Controller, object], None]
