"""The l0 controller and the compression process: a plain state machine over reduced numbers.

:class:`Controller` is a run's controller state in Python numbers: what a checkpoint saves, the progress line
reads and :class:`~warp_lattice.engine.control.DeviceControl` starts from and writes back (``sync_to``). The rules
run on the device (``kernels/control.py``, for 1..B worlds), once per iteration, on the iteration's statistics;
the tests hold them to a plain reference (``tests/reference_controller.py``), decision for decision.

Rules per iteration (thesis Appendix I.6), with the band [valence_min, valence_max]:

1. a node below the band and another above it: a random step of 2-10 l0_steps and random
   sign (the thesis's jam breaker);
2. a node above the band: l0 -= l0_step;
3. a node below the band: l0 += l0_step;
4. all in the band and some |v| >= v_eps: l0 += l0_step (expansion) where allowed, else wait;
5. otherwise: equilibrium.

"Some |v| >= v_eps" is the thesis's test of the largest move; with ``still_fraction`` > 0 it is "more than
floor(still_fraction N) nodes moved at v_eps or faster", so that a lattice whose bulk is still is not held by the
slow creep of a few of its nodes somewhere (rarely absent from a large lattice).

Phases (Appendix I.7): ``grow`` -> equilibrium ("before_compression") -> ``pad_down`` (the pad
moves pad_step per iteration from the top to ``depth`` of the height) -> ``pad_hold`` (wait for
equilibrium) -> ``pad_up`` (back to the top; one compression done) -> ``relax`` (wait for
equilibrium) -> ``pad_down`` again, until ``count`` compressions -> ``done``
("after_compression").

"A node" above means more than ``outlier_fraction`` N nodes (at least one): with the default 1e-4,
exactly the thesis's rule below 10,000 nodes; among millions of nodes one node outside [3, 12]
somewhere is near certain at any l0, and would keep the rules firing for ever.

Our rules where the literal ones fail (SPEC.md, each a parameter, each counted in the report):

- expansion is off while the pad moves down, waits and moves up (``expand_during_pad``);
- once a phase has lowered l0, expansion is off for the rest of that phase
  (``lock_expansion_after_lowering``): no ceiling limit cycle;
- in ``relax`` expansion stops at ``relax_l0_cap`` times the before-compression l0;
- the jam detector: a window of ``jam_window`` iterations with at least ``jam_min_flips``
  raises and as many lowerings and a net l0 change of at most ``jam_max_net_steps`` steps
  (alternation), or with at least ``jam_min_flips`` firings of the thesis's breaker (both at
  once, persisting), is a jam (judged while the lattice waits for an equilibrium, not while the
  pad travels: ``jam_during_pad_travel``); every node then gets a Gaussian velocity kick of
  ``kick_fraction`` l0, growing by ``kick_growth`` for each consecutive jammed window up to
  ``kick_max_fraction`` l0; each window without a jam steps the kick back down one level (a jam
  that pauses for a window does not restart from the smallest kick);
- a jam the kicks do not free (the kick level at ``jam_let_be_level``: four windows at the largest kick
  by default) is the lattice's, not l0's: the most nodes outside the band in an iteration of that
  window are let be for the rest of the phase, without a kick, and each further jammed window adds
  those it then finds (failure mode 7: a cube of 3,000 nodes kept one node below the band and one
  above it through its last relax, kicked every window at a quarter of l0, and never came to rest);
- a growth whose still lattice does not fill the envelope grows on (failure mode 8, ``grow_refill_cap``): once a
  lowering has locked expansion (rule 2) the growth's equilibrium can come with the lattice short of the walls (at
  c_D 1.25, 22 of 410 cube runs); the fill probe is asked there, and while it says no the refill target rises by
  ``refill_growth`` and l0 grows to it one step an iteration, as after a compression, up to ``grow_refill_cap``
  times the l0 of the first such equilibrium (and settles where the band holds it back);
- a refill the band settled short of the envelope goes on past the band (failure mode 9, ``refill_past_band``): where
  the still lattice of a settled refill does not fill, the most nodes above the band in an iteration of the refill
  are let be for the rest of the relax and the refill aims at the before-compression l0 again (at c_D 1.25 the
  last refill of 2 of 410 cube runs settled 1-2 % below it, a node passing 12 at each step, and the runs ended with
  surface coverage 0.94-0.95);
- a relax does not raise l0 past its refill's target (failure mode 11, ``relax_l0_over``, off by default): at the
  spacing pace the band's raise for the top nodes that lag behind the released lattice overshoots the target and
  nothing lowers it again (10^5 nodes: 1.066 times the target, valence 10.67 against the thesis pace's 9.01); a rise
  past (1 + relax_l0_over) times the target is held, and a still lattice's nodes below the band there are let be;
- no relax ends on an unchecked refill (failure mode 12, ``refill_settled_check``, off by default): a refill that a
  let-be settled (``let_be_holds_l0``) asked no fill check, and at 10^6 nodes the lattice after the compressions
  ended 3.2 s short of the top; with it every settled refill asks the check (``refill_settled_check_last``: only
  the last relax's), and one that does not fill goes on as rule 9's does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

from warp_lattice.scene.params import CompressionParams, ControllerParams
from warp_lattice.scene.scale import Scale


class Phase(str, Enum):
    GROW = "grow"
    PAD_DOWN = "pad_down"
    PAD_HOLD = "pad_hold"
    PAD_UP = "pad_up"
    RELAX = "relax"
    DONE = "done"


@dataclass(frozen=True)
class Decision:
    """What the next iteration uses, and what happened."""

    l0: float
    pad_height: float
    rule: str
    """breaker | lower | raise | expand | wait | equilibrium"""
    kick_sigma: float = 0.0
    kick_seed: int = 0
    events: tuple[str, ...] = ()
    """Any of: before_compression, compression_done, after_compression, jam_kick."""


@dataclass
class ControllerCounters:
    """How often each rule fired; goes to the report."""

    breaker: int = 0
    lower: int = 0
    raise_: int = 0
    expand: int = 0
    expand_capped: int = 0
    refill: int = 0
    fill_checks: int = 0
    wait: int = 0
    equilibrium: int = 0
    jam_kicks: int = 0
    lower_futile: int = 0
    jam_let_be: int = 0
    grow_fill_checks: int = 0
    refill_past_band: int = 0
    relax_held: int = 0

    def as_dict(self) -> dict[str, int]:
        return {k.rstrip("_"): v for k, v in self.__dict__.items()}


@dataclass
class Controller:
    """A run's controller state: the device's rows in Python numbers (where :meth:`DeviceControl.sync_to` writes
    them)."""

    params: ControllerParams
    compression: CompressionParams
    scale: Scale
    pad_top: float
    """Pad height at rest (top of the envelope along Z)."""
    pad_bottom: float
    """Lowest pad height: bottom + depth * height."""
    key: int
    """The key of this run's draws (:func:`warp_lattice.engine.draws.stream_key` of its seed)."""
    draws: int = 0
    """Draws taken so far: the counter of the next one."""
    phase: Phase = Phase.GROW
    l0: float = 0.0
    pad: float = 0.0
    compressions: int = 0
    lowered: bool = False
    l0_before: float = 0.0
    refill_target: float = 0.0
    """l0 that ``refill`` grows to in ``relax``: l0_before, raised by ``refill_growth`` each time the still lattice
    was found not to fill the envelope (``fill_probe``), up to the relax cap. In ``grow``: 0 until the growth's still
    lattice is found not to fill, then its l0 raised the same way, up to the growth's cap (failure mode 8)."""
    grow_refill_from: float = 0.0
    """The l0 of the growth's first equilibrium that did not fill the envelope (0: none), which
    ``grow_refill_cap`` is a multiple of."""
    relax_peak: float = 0.0
    """The highest l0 of the current refill (``relax``, or the growth's)..."""
    relax_peak_iteration: int = 0
    """...and the iteration it was reached at."""
    refill_settled: bool = False
    """The refill (``relax``'s, or the growth's) stopped where the valence band let it: its l0 had not passed its
    highest value for
    ``refill_stall_windows`` jam windows (the refill and the band alternating without progress); the fill probe no
    longer raises the target."""
    refill_above: int = 0
    """The most nodes above the band (beyond the outlier allowance) in an iteration of this relax's refill before it
    settled: what failure mode 9 lets be."""
    lower_from: float = -1.0
    """The highest l0 at a lowering of this phase's run of lowering (-1: none), over the pressed height there (see
    ``_pressed_height``); the run begins again where the count above the band has fallen."""
    lower_from_above: int = 0
    """Nodes above the band beyond the outlier allowance when that run began."""
    let_be: int = 0
    """Nodes above the band that this phase lets be: a run of lowering did not bring them in (failure mode 6), or
    a jam the kicks did not free (failure mode 7)."""
    let_be_below: int = 0
    """Nodes below the band that this phase lets be: a jam the kicks did not free (failure mode 7)."""
    iteration: int = 0
    counters: ControllerCounters = field(default_factory=ControllerCounters)
    fill_probe: Callable[[], bool] | None = None
    """Called when the lattice is still after a refill: whether it fills the envelope (None: taken as filled)."""
    _window_raises: int = 0
    _window_breakers: int = 0
    _window_lowers: int = 0
    _window_above: int = 0
    """The most nodes above the band (beyond the allowance) in an iteration of this jam window..."""
    _window_below: int = 0
    """...and below it: what rule 7 lets be (a jam's count at the window's end alone can miss it: a node that
    passes 12 every other iteration is below it at every even one)."""
    _window_l0: float = 0.0
    _kick_level: int = 0

    def __post_init__(self):
        self.l0 = self.scale.l0_start
        self.pad = self.pad_top
        self._window_l0 = self.l0

    @property
    def done(self) -> bool:
        return self.phase is Phase.DONE

    def expansion_allowed(self) -> bool:
        """Whether rule 4 may raise l0 in the current phase."""
        if self.phase in (Phase.PAD_DOWN, Phase.PAD_HOLD, Phase.PAD_UP) and not self.params.expand_during_pad:
            return False
        return not (self.params.lock_expansion_after_lowering and self.lowered)

    @property
    def outlier_allowance(self) -> int:
        """Nodes allowed outside the valence band before a band rule fires: floor(outlier_fraction N)."""
        return int(self.params.outlier_fraction * self.scale.nodes)

    def _still_count(self, fraction: float) -> int:
        """floor(fraction N) nodes that may move at v_eps or faster in a still lattice; -1 where ``fraction`` is 0
        (the thesis's test: the largest move below v_eps)."""
        return int(fraction * self.scale.nodes) if fraction > 0 else -1

    @property
    def still_allowance(self) -> int:
        """The still test's allowance of the growth and the last relax (``still_fraction``)."""
        return self._still_count(self.params.still_fraction)

    @property
    def still_allowance_between(self) -> int:
        """:attr:`still_allowance` of the holds and the relaxes before the last (``still_fraction_between``; -1
        there: the same as the measured phases')."""
        f = self.params.still_fraction_between
        return self.still_allowance if f < 0 else self._still_count(f)

    @property
    def rest_speed(self) -> float:
        """The speed the stepper counts nodes at for the still test (``StepConstants.rest_speed``): v_eps where some
        phase's test counts, 0 (no count) where the largest move decides in every phase."""
        return self.scale.v_eps if max(self.still_allowance, self.still_allowance_between) >= 0 else 0.0
