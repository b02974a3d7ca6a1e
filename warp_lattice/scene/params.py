"""Parameters: frozen dataclasses, loaded from a TOML scene file and validated in one place.

Lengths in the controller are *relative to L*, the edge of the cube of the envelope's
volume, so the cube of side 1000 gives exactly the thesis's numbers (l0_step 0.1,
v_eps 0.01). See :mod:`warp_lattice.scene.scale` for the rule that turns them into scene units.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from warp_lattice.errors import ParamError
from warp_lattice.scene.fields import SECTION_NAMES, _build, _check, _check_fields, _suggest
from warp_lattice.scene.toml_input import load_toml, parse_assignments  # noqa: F401  (older imports)

INT32_MAX = 2**31 - 1
PRIMITIVES = ("box", "sphere", "tetrahedron", "torus", "dumbbell")
INSIDE_TESTS = ("hybrid", "winding")
SPRING_POSITIONS = ("temporary", "current")


@dataclass(frozen=True)
class EnvelopeParams:
    """The closed volume to fill: a mesh file or a named primitive."""

    mesh: str = ""
    """Mesh file (any format trimesh reads), relative to the scene file. Empty: use ``primitive``."""
    primitive: str = "box"
    """One of box, sphere, tetrahedron, torus, dumbbell (used when ``mesh`` is empty)."""
    size: float = 1000.0
    """Primitive size in scene units: box side, sphere diameter, tetrahedron edge, torus outer diameter,
    dumbbell length."""
    up_axis: str = "z"
    """Axis the compression pad moves along (x, y or z); USD output is written Z-up."""
    repair: bool = False
    """Try trimesh's repair (merge vertices, fix winding, fill holes) before validating."""
    meters_per_unit: float = 0.001
    """Scale written to USD (metersPerUnit); 0.001: scene units are millimetres."""

    def __post_init__(self):
        _check_fields(self)
        if not self.mesh and self.primitive not in PRIMITIVES:
            raise ParamError(
                f"envelope.primitive = {self.primitive!r} is unknown; choose one of {', '.join(PRIMITIVES)}"
            )
        _check(self.size > 0 and math.isfinite(self.size), "envelope.size", self.size, "must be positive")
        _check(self.up_axis in ("x", "y", "z"), "envelope.up_axis", self.up_axis, "must be x, y or z")
        _check(self.meters_per_unit > 0, "envelope.meters_per_unit", self.meters_per_unit, "must be positive")


@dataclass(frozen=True)
class SimulationParams:
    """The particle-spring system (thesis section 3.2, Appendix I.3-I.4)."""

    nodes: int = 100
    """Number of nodes N (exact)."""
    seed: int = 1
    """Seed of the initial positions and of every random choice of the controller."""
    c_D: float = 1.15
    """Spring creation threshold D = c_D * l0; must lie in (1, sqrt 2)."""
    attraction_ratio: float = 0.025
    """k_a = attraction_ratio * k."""
    damping: float = 0.95
    """v *= damping after the move (Appendix I.3: 0.95; the pseudocode: 0.99)."""
    min_mean_valence: float = 3.0
    """k = 1 / max(mean valence of the previous iteration, this). The step is stable for a pair of nodes only while
    2k < 1 + 1 / (1 + 2 damping) (1.34 at 0.95): at 1, a lattice that a jam kick scatters into lone pairs (mean
    valence < 1) throws every pair that meets apart faster than it came, and boils for ever; 3 keeps a pair and a
    chain of three stable (the growth's first iterations, and any scattered lattice, condense)."""
    force_pass: str = "gather"
    """The one force pass, "gather": each node finds its springs among its Verlet candidates and sums their forces
    in fixed point (no atomics: the same sum in any order, on any device); the spring buffer is filled only for
    snapshots. (The thesis's formulation, every spring into a buffer with forces accumulated per spring by float
    atomics, gave the same springs and forces up to rounding and is no longer offered.)"""
    verlet_skin: float = 0.25
    """Gather pass: springs are looked up in a Verlet candidate list of radius D (1 + skin), rebuilt only when
    the nodes' moves since the build (bounded from each iteration's largest move) or the growth of D could
    have used the skin up: exact. 0 builds the list, of radius D, from the hash grid every iteration."""
    reorder_every: int = 1
    """Sort the nodes' memory slots by hash cell at every this-many candidate-list builds (0: never). Outputs
    keep the input order of the nodes."""
    edge_capacity_per_node: float = 8.0
    """Initial spring-buffer capacity per node; the buffer grows on overflow, springs are never dropped."""
    inside_test: str = "hybrid"
    """How the side of the envelope is decided: "hybrid" (the face normal where the closest surface point
    lies well inside a face, where it is exact; the winding number near edges and vertices) or "winding"
    (the winding number everywhere: the same answers, several times dearer on large meshes)."""
    winding_accuracy: float = 2.0
    """Accuracy of the winding-number inside test (Warp's ``accuracy``, higher is more exact)."""
    max_iterations: int = 400_000
    """Guard: a run that has not finished by then ends with ``converged: false``."""
    struts_inside: bool = True
    """A spring exists only where the segment between its nodes stays inside the envelope (tested only where the
    envelope is not convex, and only for pairs near its surface). False: the thesis's rule, any pair within D."""
    strut_tolerance: float = 0.02
    """How far a strut may pass outside the envelope with all its pull, as a fraction of l0 (see strut_fade)."""
    strut_fade: float = 2.0
    """A strut passing more than strut_tolerance outside keeps part of its pull, falling linearly with its depth
    outside to none at strut_fade x strut_tolerance, where it stops being a strut (and its nodes only repel), so
    that the force changes continuously as a strut leaves; in [1, 5]. 1: no fade, all or nothing at the tolerance,
    where a strut can come and go for ever (its pull moves its nodes back and forth across the tolerance) and keep
    a lattice from ever being still."""
    spring_positions: str = "temporary"
    """Where an iteration's springs and forces are taken: "temporary", at t = x + v (the thesis's pseudocode and
    section 3.2), or "current", at x (the velocity of the last iteration not looked ahead by)."""

    @property
    def sign_mode(self) -> int:
        """The kernels' code for ``inside_test``."""
        return INSIDE_TESTS.index(self.inside_test)

    def __post_init__(self):
        _check_fields(self)
        _check(self.nodes >= 1, "simulation.nodes", self.nodes, "must be at least 1")
        _check(self.nodes <= INT32_MAX, "simulation.nodes", self.nodes, f"is above {INT32_MAX} (int32 node indices)")
        _check(self.seed >= 0, "simulation.seed", self.seed, "must be >= 0")
        _check(1.0 < self.c_D < math.sqrt(2.0), "simulation.c_D", self.c_D, "must lie in (1, sqrt 2)")
        _check(0.0 < self.damping <= 1.0, "simulation.damping", self.damping, "must lie in (0, 1]")
        _check(0.0 <= self.attraction_ratio <= 1.0, "simulation.attraction_ratio", self.attraction_ratio,
               "must lie in [0, 1]")
        _check(self.min_mean_valence > 0, "simulation.min_mean_valence", self.min_mean_valence, "must be positive")
        _check(self.edge_capacity_per_node > 0, "simulation.edge_capacity_per_node", self.edge_capacity_per_node,
               "must be positive")
        _check(self.force_pass == "gather", "simulation.force_pass", self.force_pass,
               "must be gather (the scatter pass gave the same springs and forces and is no longer offered: "
               "remove the key)" if self.force_pass == "scatter" else "must be gather")
        _check(self.reorder_every >= 0, "simulation.reorder_every", self.reorder_every, "must be >= 0")
        _check(0.0 <= self.verlet_skin <= 4.0, "simulation.verlet_skin", self.verlet_skin, "must lie in [0, 4]")
        _check(self.spring_positions in SPRING_POSITIONS, "simulation.spring_positions", self.spring_positions,
               f"must be one of {', '.join(SPRING_POSITIONS)}")
        _check(self.inside_test in INSIDE_TESTS, "simulation.inside_test", self.inside_test,
               f"must be one of {', '.join(INSIDE_TESTS)}")
        _check(self.winding_accuracy > 0, "simulation.winding_accuracy", self.winding_accuracy, "must be positive")
        _check(0.0 <= self.strut_tolerance <= 0.5, "simulation.strut_tolerance", self.strut_tolerance,
               "must lie in [0, 0.5]")
        _check(1.0 <= self.strut_fade <= 5.0, "simulation.strut_fade", self.strut_fade, "must lie in [1, 5]")
        _check(self.max_iterations >= 1, "simulation.max_iterations", self.max_iterations, "must be at least 1")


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
        # relative to L: a step of more than a tenth of the envelope an iteration is no controller
        _check(0 < self.l0_step <= 0.1, "controller.l0_step", self.l0_step, "must lie in (0, 0.1] (relative to L)")
        _check(0 < self.v_eps <= 0.1, "controller.v_eps", self.v_eps, "must lie in (0, 0.1] (relative to L)")
        _check(self.lower_follow_ratio == 0 or self.lower_follow_ratio > 1, "controller.lower_follow_ratio",
               self.lower_follow_ratio, "must be 0 (off) or > 1")
        _check(self.pace in ("thesis", "spacing"), "controller.pace", self.pace, "must be one of thesis, spacing")
        for name in ("spacing_l0_step", "spacing_v_eps", "spacing_pad_step"):
            value = getattr(self, name)
            _check(0 < value <= 1, f"controller.{name}", value, "must lie in (0, 1] (a fraction of the spacing)")
        _check(self.step_reference_nodes >= 1, "controller.step_reference_nodes", self.step_reference_nodes,
               "must be at least 1")
        _check(0 < self.breaker_min_steps <= self.breaker_max_steps, "controller.breaker_min_steps",
               self.breaker_min_steps, "must be positive and <= breaker_max_steps")
        _check(self.breaker_max_steps <= 1000, "controller.breaker_max_steps", self.breaker_max_steps,
               "must be at most 1000 (l0 steps)")
        _check(self.relax_l0_cap == 0 or self.relax_l0_cap >= 1, "controller.relax_l0_cap", self.relax_l0_cap,
               "must be 0 (off) or >= 1")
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


@dataclass(frozen=True)
class CompressionParams:
    """The compression process (section 3.4, Appendix I.7)."""

    count: int = 3
    """Compressions in all; 0 stops at the first equilibrium."""
    depth: float = 0.5
    """The pad travels down to this fraction of the envelope's height (thesis: half)."""
    pad_step_ratio: float = 1.0
    """Pad travel per iteration, in l0 steps (thesis: 'similarly to the l0 step')."""
    mode: str = "auto"
    """"pad": a flat pad along the up axis (the thesis's); "contract": the envelope contracts towards its interior
    (every node kept an inset inside the surface, the inset growing until the contracted envelope holds ``depth``
    of the volume) and back; "auto": the pad, unless it would push nodes where they have no room below (over a
    cavity, an arch or an overhang): see :mod:`warp_lattice.engine.compression`. The report says which ran and why."""

    def __post_init__(self):
        _check_fields(self)
        _check(self.mode in ("auto", "pad", "contract"), "compression.mode", self.mode,
               "must be one of auto, pad, contract")
        _check(self.count >= 0, "compression.count", self.count, "must be >= 0")
        _check(0.0 < self.depth < 1.0, "compression.depth", self.depth, "must lie in (0, 1)")
        _check(self.pad_step_ratio > 0, "compression.pad_step_ratio", self.pad_step_ratio, "must be positive")


@dataclass(frozen=True)
class FillParams:
    """When a lattice fills its envelope (lengths in s, the mean strut length; see :mod:`warp_lattice.analysis.fill`).

    Every report state is measured; the final lattice must pass for the run to converge (``gate``), and after
    each compression the refill goes on until the still lattice passes (``controller.refill_growth``).
    """

    gate: bool = True
    """A final lattice that fails a threshold below ends the run with ``converged: false`` and the reason."""
    coverage_min: float = 0.97
    """Least share of the envelope's surface with a node within ``coverage_radius``."""
    coverage_radius: float = 0.75
    """Radius of the coverage test, in s."""
    void_max: float = 0.85
    """Largest 99th percentile of the distance from a point inside the envelope to the nearest node, in s."""
    top_gap_max: float = 0.25
    """Largest gap between the top of the envelope and the top of the lattice along the pad's axis, in s."""
    strut_exit_max: float = 0.05
    """Deepest a strut may reach outside the envelope, in s."""
    surface_samples: int = 4000
    """Points on the surface the coverage is measured at."""
    interior_samples: int = 8000
    """Points in the volume the void is measured at."""

    def __post_init__(self):
        _check_fields(self)
        _check(0.0 <= self.coverage_min <= 1.0, "fill.coverage_min", self.coverage_min, "must lie in [0, 1]")
        _check(self.coverage_radius > 0, "fill.coverage_radius", self.coverage_radius, "must be positive")
        _check(self.void_max > 0, "fill.void_max", self.void_max, "must be positive")
        _check(self.top_gap_max > 0, "fill.top_gap_max", self.top_gap_max, "must be positive")
        _check(self.strut_exit_max > 0, "fill.strut_exit_max", self.strut_exit_max, "must be positive")
        _check(100 <= self.surface_samples <= 10_000_000, "fill.surface_samples", self.surface_samples,
               "must lie in [100, 1e7]")
        _check(100 <= self.interior_samples <= 10_000_000, "fill.interior_samples", self.interior_samples,
               "must lie in [100, 1e7]")


@dataclass(frozen=True)
class StructureParams:
    """What the run does to the final lattice after its last compression (see :mod:`warp_lattice.analysis.bracing`)."""

    brace: bool = True
    """Find the mechanisms of the final lattice and add the fewest, shortest struts that remove them (a rigid
    frame); False keeps the lattice as the method made it (the mechanisms are still counted)."""
    brace_radius: float = 1.5
    """Bracing struts join nodes within this many mean strut lengths of each other..."""
    brace_max_radius: float = 4.0
    """...growing by half, up to this, while a mechanism has no candidate within the radius."""
    brace_exit: float = 0.02
    """Deepest a bracing strut may reach outside the envelope, in mean strut lengths."""
    rigidity_method: str = "auto"
    """"dense" (every eigenpair of R^T R), "lobpcg" (the iterative eigensolver) or "auto" (dense up to 400 nodes)."""

    def __post_init__(self):
        _check_fields(self)
        _check(self.brace_radius > 1.0, "structure.brace_radius", self.brace_radius, "must be > 1 (mean lengths)")
        _check(self.brace_max_radius >= self.brace_radius, "structure.brace_max_radius", self.brace_max_radius,
               "must be >= structure.brace_radius")
        _check(self.brace_exit >= 0, "structure.brace_exit", self.brace_exit, "must be >= 0")
        _check(self.rigidity_method in ("auto", "dense", "lobpcg"), "structure.rigidity_method",
               self.rigidity_method, "must be one of auto, dense, lobpcg")


@dataclass(frozen=True)
class OutputParams:
    """What the recorders keep."""

    every: int = 500
    """Iterations between time samples and log rows; the last iteration is always sampled."""

    def __post_init__(self):
        _check_fields(self)
        _check(self.every >= 1, "output.every", self.every, "must be at least 1")


@dataclass(frozen=True)
class Params:
    """Every parameter of a run."""

    envelope: EnvelopeParams = field(default_factory=EnvelopeParams)
    simulation: SimulationParams = field(default_factory=SimulationParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    compression: CompressionParams = field(default_factory=CompressionParams)
    fill: FillParams = field(default_factory=FillParams)
    structure: StructureParams = field(default_factory=StructureParams)
    output: OutputParams = field(default_factory=OutputParams)

    def replace(self, **sections: dict[str, Any]) -> Params:
        """A copy with some fields of some sections changed: ``p.replace(simulation={"nodes": 8})``."""
        changes = {}
        for name, values in sections.items():
            if name not in _SECTIONS:
                raise ParamError(f"unknown parameter section {name!r}{_suggest(name, _SECTIONS)}")
            current = getattr(self, name)
            changes[name] = _build(_SECTIONS[name], {**dataclasses.asdict(current), **values}, name)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (the TOML layout)."""
        return dataclasses.asdict(self)


_SECTIONS = {
    "envelope": EnvelopeParams,
    "simulation": SimulationParams,
    "controller": ControllerParams,
    "compression": CompressionParams,
    "fill": FillParams,
    "structure": StructureParams,
    "output": OutputParams,
}
_TOP_LEVEL = ("name", "description")
SECTION_NAMES.update({cls.__name__: name for name, cls in _SECTIONS.items()})


def params_from_dict(data: dict[str, Any]) -> Params:
    """Build and validate :class:`Params` from the TOML layout (sections of key = value)."""
    for key in data:
        if key not in _SECTIONS and key not in _TOP_LEVEL:
            raise ParamError(f"unknown scene key {key!r}{_suggest(key, [*_SECTIONS, *_TOP_LEVEL])}")
    for key in _TOP_LEVEL:
        if key in data and not isinstance(data[key], str):
            raise ParamError(f"scene key {key!r} must be a string, got {type(data[key]).__name__}")
    sections = {}
    for name, cls in _SECTIONS.items():
        values = data.get(name, {})
        if not isinstance(values, dict):
            raise ParamError(f"scene section [{name}] must be a table, got {type(values).__name__}")
        sections[name] = _build(cls, values, name)
    return Params(**sections)
