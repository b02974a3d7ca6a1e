"""The controller's parameters (section ``[controller]``): the thesis's l0 controller and our rules where its literal
rules fail. Part of :mod:`warp_lattice.scene.params`, which re-exports it."""

from __future__ import annotations

from dataclasses import dataclass

from warp_lattice.errors import ParamError
from warp_lattice.scene.fields import _check, _check_fields


@dataclass(frozen=True)
class ControllerParams:
    """The l0 controller (section 3.4, Appendix I.6) and our rules where the literal rules fail."""

    valence_min: int = 3
    """Lower end of the valence band."""
    valence_max: int = 12
    """Upper end of the valence band."""
    outlier_fraction: float = 1e-4
    """A band rule fires when more than floor(outlier_fraction N) nodes are outside the band (thesis: any
    node, which this is for N < 1 / outlier_fraction). Large lattices always have a few."""
    l0_start: float = 0.0
    """Initial l0, relative to L (thesis: 0)."""
    l0_step: float = 1e-4
    """l0 change per iteration, relative to L (thesis: 0.1 in the 1000-cube)."""
    v_eps: float = 1e-5
    """Equilibrium speed, relative to L (thesis: 0.01 in the 1000-cube)."""
    still_fraction: float = 0.0
    """The lattice counts as moving (rule 4: expansion or a wait, not yet equilibrium) when more than
    floor(still_fraction N) of its nodes moved at v_eps or faster in the iteration. 0: the thesis's test, its largest
    move at v_eps or faster. A large lattice is seldom still everywhere at once: somewhere a few nodes creep, and
    waiting for the last of them is most of a run at thousands of nodes."""
    still_fraction_between: float = -1.0
    """The still test of the equilibria between the measured states: the holds under the pad and the relaxes after
    every compression but the last (the method measures the growth's end, "before compression", and the last
    relax's, "after compression"); the lattice counts as moving while more than floor(still_fraction_between N)
    nodes moved at v_eps or faster. -1: ``still_fraction``'s test there too; 0: the largest move's. A pressed
    lattice creeps: most of a hold waits for its last few hundredths of a spacing of flow, which the next
    compression undoes."""
    step_reference_nodes: int = 1000
    """Above this N, l0_step, v_eps and the pad step shrink with the spacing, by (N_ref / N)^(1/3)."""
    pace: str = "thesis"
    """How far l0, the pad and the equilibrium speed step: "thesis": l0_step, v_eps and compression.pad_step_ratio
    (relative to L, shrinking above step_reference_nodes); "spacing": the ``spacing_*`` fractions of the expected
    spacing s at every N (see :mod:`warp_lattice.scene.scale`)."""
    spacing_l0_step: float = 1e-3
    """With pace "spacing": l0 change per iteration, in s (the thesis's pace at step_reference_nodes)."""
    spacing_v_eps: float = 1e-4
    """With pace "spacing": equilibrium speed, in s per iteration (the thesis's at step_reference_nodes; 1e-3 ended
    the growth early: lattices 7 % shorter, the before-compression states short of the walls)."""
    spacing_pad_step: float = 1e-2
    """With pace "spacing": pad travel per iteration, in s."""
    spacing_pad_stroke: int = 0
    """With pace "spacing": the most iterations the pad may take to travel L / 2 (half the edge of the cube of the
    envelope's volume). Above N = (2 spacing_pad_step spacing_pad_stroke)^3 (10^6 at 5,000) the pad step grows to
    L / (2 spacing_pad_stroke), so a run's six strokes stop growing as N^(1/3) (64,600 iterations at 10^7 nodes
    with the fixed step). The pad stays slower than a growing lattice's outer nodes (l0's growth moves them about
    N^(1/3) / 2 spacing_l0_step s an iteration). 0: no bound (spacing_pad_step at every N)."""
    breaker_min_steps: float = 2.0
    """Thesis jam breaker (a node < band and another > band): random step of this many l0_steps at least..."""
    breaker_max_steps: float = 10.0
    """...and at most, of random sign."""
    expand_during_pad: bool = False
    """Failure mode 1. True is the thesis taken literally: the expansion rule runs while the pad moves and waits."""
    lock_expansion_after_lowering: bool = True
    """Failure mode 2: once a phase has had to lower l0, the expansion rule is off for the rest of it."""
    relax_l0_cap: float = 1.15
    """Failure mode 4: after a compression, expansion stops at relax_l0_cap * (l0 before compression); 0: off."""
    refill: bool = True
    """Failure mode 5: once the pad is back, l0 grows (one l0_step an iteration, while the valences stay in the
    band) back to the l0 before compression, whatever it lowered while the pad pressed, so that the lattice
    fills the envelope again; no other rule locks this out. False: the rules before this one (no refill)."""
    lower_follow_ratio: float = 1.15
    """Failure mode 6: lowering within a phase (the count above the band never falling below where it began)
    that took l0 below 1 / lower_follow_ratio of its highest value at a lowering, the pad's travel allowed for
    (l0 over the height left under the pad), is futile: the lattice no longer presses on the envelope and shrinks
    with l0, so no valence falls. The nodes above are let be for the rest of the phase (and any node that passes
    the band later while l0 is still below that bound), the expansion lock of failure mode 2 is lifted, and the
    refill goes on. 0: off (lowering goes on, down to l0 = 0)."""
    refill_growth: float = 0.01
    """When the lattice is still after its refill but does not fill the envelope (the ``[fill]`` thresholds), the
    refill target rises by this fraction and relax goes on, up to relax_l0_cap times the l0 before compression."""
    refill_stall_windows: int = 5
    """A refill whose l0 has not passed its highest value of the relax (or of the growth's refill) for this many jam
    windows (the refill and the valence band alternating without progress) stops at the l0 it has."""
    refill_past_band: bool = True
    """Failure mode 9: where a refill has settled (``refill_stall_windows``: the band pushed it back) and its still
    lattice does not fill the envelope, the most nodes above the band in an iteration of that refill are let be for
    the rest of the relax, and the refill aims at the before-compression l0 again (or refill_growth past the l0 it
    has, up to the relax cap); the fill comes before the band's ceiling for those nodes (the report's max_valence
    says how far they went). False: a settled refill ends the relax where it is."""
    grow_refill_cap: float = 2.0
    """Failure mode 8: where the growth's still lattice does not fill the envelope (the ``[fill]`` thresholds; a
    lowering has locked expansion, rule 2, with the lattice short of the walls), the growth goes on: its refill
    target rises by refill_growth per such equilibrium and l0 grows to it one l0_step an iteration, as the refill
    does after a compression, up to grow_refill_cap times the l0 of the first such equilibrium. Needs ``refill`` and
    the fill gate. 0: off (the growth ends at its first equilibrium, filled or not)."""
    jam_window: int = 1000
    """Failure mode 3: iterations per window of the alternation detector."""
    jam_min_flips: int = 20
    """A window with at least this many raises (valence < band) and as many lowerings (valence > band)..."""
    jam_max_net_steps: float = 20.0
    """...and a net l0 change of at most this many steps is a jam: every node gets a velocity kick."""
    jam_during_pad_travel: bool = False
    """Judge jams also while the pad moves (it drives the lattice then, and its flips end when it stops)."""
    kick_fraction: float = 0.02
    """Standard deviation of the first kick per axis, as a fraction of l0."""
    kick_growth: float = 2.0
    """Each consecutive jammed window multiplies the kick by this..."""
    kick_max_fraction: float = 0.25
    """...up to this fraction of l0."""
    jam_let_be_level: int = 8
    """Failure mode 7: a jam the kicks do not free, the kick level (one up for each jammed window, one down for each
    free one) at ``jam_let_be_level``, is the lattice's, not l0's: the most nodes outside the band in an iteration
    of that window are let be for the rest of the phase (no kick; the count grows with each such window), so the
    phase can reach its equilibrium. 0: never (kicks for ever)."""

    relax_l0_over: float = 0.0
    """Failure mode 11: in ``relax`` no rule raises l0 past (1 + relax_l0_over) times the refill's target (the
    before-compression l0, or what the fill checks raised it to). A step there is held: the band's raise for nodes
    below it (a still lattice's nodes below the band at that l0 are then let be for the rest of the relax, so the
    relax can end and its fill check decide whether l0 must grow; that check is made even where the refill has
    settled, and a lattice that does not fill then goes on as rule 9's does), a breaker's upward step, an expansion.
    At the spacing pace l0 steps faster than a large lattice follows the pad's release: its top nodes stay below the
    band while the lattice climbs back, the raise they ask for is past the target when the lattice arrives, and no
    lowering brings it back (a pressed lattice's valences stay in the wide band): at 10^5 nodes the last relax
    ended at 1.066 times the target, valence 10.67 against the thesis pace's 9.01. 0: off (the rules alone)."""
    let_be_holds_l0: bool = False
    """With rule 7's let-be in the growth or a relax, that phase's refill also ends at the l0 it has (its target
    lowered to it, the refill settled; a later fill check may still raise it, rules 8 and 9). A refill going on
    past the let-be grows l0 until more than the nodes let be are above the band, and the lattice ends denser (8,000
    nodes: average valence 10.1 against the thesis pace's 8.7). False: the refill goes on."""
    refill_settled_check: bool = False
    """Failure mode 12: a relax whose refill has settled asks the fill check at its still lattice, whatever settled
    it (rule 9 asks only where the band pushed it back with nodes above it to let be), and one that does not fill
    goes on as rule 9's does. Without it a refill that a let-be settled (``let_be_holds_l0``) ends its relax
    unchecked: at 10^6 nodes and the ``fast`` preset the lattice after the compressions ended 3.2 s short of the
    top (coverage 0.80) and the run fell back to the lattice before them. ``relax_l0_over`` > 0 asks it too."""
    refill_settled_check_last: bool = False
    """With ``refill_settled_check``: ask it only in the last relax (the one after the last compression), which no
    later compression and relax follow; a relax between compressions keeps rule 9's check alone. False: in every
    relax."""

    def __post_init__(self):
        _check_fields(self)
        _check(self.valence_min >= 0, "controller.valence_min", self.valence_min, "must be >= 0")
        if self.valence_min > self.valence_max:
            raise ParamError(
                f"controller.valence_min = {self.valence_min} is above controller.valence_max = {self.valence_max}"
            )
        _check(0.0 <= self.outlier_fraction < 0.5, "controller.outlier_fraction", self.outlier_fraction,
               "must lie in [0, 0.5)")
        _check(self.l0_start >= 0, "controller.l0_start", self.l0_start, "must be >= 0")
        _check(0.0 <= self.still_fraction < 0.5, "controller.still_fraction", self.still_fraction,
               "must lie in [0, 0.5)")
        _check(self.still_fraction_between == -1 or 0.0 <= self.still_fraction_between < 0.5,
               "controller.still_fraction_between", self.still_fraction_between,
               "must be -1 (as still_fraction) or lie in [0, 0.5)")
        # relative to L: a step of more than a tenth of the envelope an iteration is no controller
        _check(0 < self.l0_step <= 0.1, "controller.l0_step", self.l0_step, "must lie in (0, 0.1] (relative to L)")
        _check(0 < self.v_eps <= 0.1, "controller.v_eps", self.v_eps, "must lie in (0, 0.1] (relative to L)")
        _check(self.lower_follow_ratio == 0 or self.lower_follow_ratio > 1, "controller.lower_follow_ratio",
               self.lower_follow_ratio, "must be 0 (off) or > 1")
        _check(self.pace in ("thesis", "spacing"), "controller.pace", self.pace, "must be one of thesis, spacing")
        for name in ("spacing_l0_step", "spacing_v_eps", "spacing_pad_step"):
            value = getattr(self, name)
            _check(0 < value <= 1, f"controller.{name}", value, "must lie in (0, 1] (a fraction of the spacing)")
        _check(self.spacing_pad_stroke >= 0,
               "controller.spacing_pad_stroke", self.spacing_pad_stroke, "must be 0 (no bound) or a positive integer")
        _check(self.step_reference_nodes >= 1, "controller.step_reference_nodes", self.step_reference_nodes,
               "must be at least 1")
        _check(0 < self.breaker_min_steps <= self.breaker_max_steps, "controller.breaker_min_steps",
               self.breaker_min_steps, "must be positive and <= breaker_max_steps")
        _check(self.breaker_max_steps <= 1000, "controller.breaker_max_steps", self.breaker_max_steps,
               "must be at most 1000 (l0 steps)")
        _check(self.relax_l0_cap == 0 or self.relax_l0_cap >= 1, "controller.relax_l0_cap", self.relax_l0_cap,
               "must be 0 (off) or >= 1")
        _check(self.relax_l0_over >= 0, "controller.relax_l0_over", self.relax_l0_over, "must be >= 0 (0: off)")
        _check(0 < self.refill_growth <= 0.5, "controller.refill_growth", self.refill_growth, "must lie in (0, 0.5]")
        _check(self.refill_stall_windows >= 1, "controller.refill_stall_windows", self.refill_stall_windows,
               "must be at least 1")
        _check(self.grow_refill_cap == 0 or self.grow_refill_cap > 1, "controller.grow_refill_cap",
               self.grow_refill_cap, "must be 0 (off) or > 1")
        _check(self.jam_window >= 10, "controller.jam_window", self.jam_window, "must be at least 10")
        _check(self.jam_min_flips >= 1, "controller.jam_min_flips", self.jam_min_flips, "must be at least 1")
        _check(self.jam_max_net_steps >= 0, "controller.jam_max_net_steps", self.jam_max_net_steps, "must be >= 0")
        _check(self.kick_fraction >= 0, "controller.kick_fraction", self.kick_fraction, "must be >= 0")
        _check(self.kick_growth >= 1, "controller.kick_growth", self.kick_growth, "must be >= 1")
        _check(self.jam_let_be_level >= 0, "controller.jam_let_be_level", self.jam_let_be_level, "must be >= 0")
        _check(self.kick_max_fraction >= self.kick_fraction, "controller.kick_max_fraction", self.kick_max_fraction,
               "must be >= kick_fraction")
