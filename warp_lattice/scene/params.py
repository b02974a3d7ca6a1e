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
from warp_lattice.scene.controller_params import ControllerParams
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
    max_iterations: int = 0
    """Guard: a run that has not finished by then ends with ``converged: false``. 0: four times the run's expected
    length, at least 400,000 (:func:`warp_lattice.scene.run_length.iteration_limit`)."""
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
        _check(self.max_iterations >= 0, "simulation.max_iterations", self.max_iterations,
               "must be 0 (automatic) or positive")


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
    keep_before: bool = True
    """Failure mode 10, with ``gate``: where the lattice after the compressions fails a threshold and the lattice
    before them passes every one, the run ends with the lattice before them (the report's ``kept`` says so and
    why); false: it ends as the compressions left it, not converged."""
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
    rigidity_check: bool = True
    """Check the final lattice's rigidity after the run (count its mechanisms, and brace them with ``brace``); False
    skips the check and the bracing: the lattice as the method made it, with no rank computed (the report's
    ``bracing`` is null). The check runs on the host and grows with N (about 4 minutes at 10^6 nodes on 2 cores,
    bench/NOTES.md "The rank check at scale"): for millions of nodes, or benchmarks of the iterations."""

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
