"""How large a run's USD will be, planned before the run: bytes per sample, expected samples, the sample budget.

A time sample holds, per node, its position (and valence) and, per strut, its two end points, its colour and its
node pair. Measured with :class:`~warp_lattice.record.usd.LatticeStage` (``bench/usd_size.py``; the same at
1,000 to 100,000 nodes), a sample costs::

    .usdc / .usd (binary):  12.3 B a node + 44.3 B a strut   (about 190-215 B a node: 2E/N is 7.7 at 100
                                                               nodes, 9.1 at 10^6)
    .usda (text):           38.5 B a node + 111.4 B a strut  (about 2.5 times more)

The run's length is :func:`warp_lattice.scene.run_length.expected_iterations`. The
default budget (:data:`DEFAULT_BUDGET`, 1 GB) thins the samples (every k-th kept) so that the expected file
stays at 80 % of it, and the recorder stops the timeline if the real run outgrows it (the states and the last
sample are always written); an explicit ``--every`` or ``--frames`` is taken as asked (with a warning above the
budget).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from warp_lattice.scene.run_length import expected_iterations

DEFAULT_BUDGET = 1_000_000_000
"""Bytes a USD may take unless asked otherwise (``--usd-budget``)."""
PER_SAMPLE = {".usdc": (12.3, 44.3), ".usd": (12.3, 44.3), ".usda": (38.5, 111.4)}
"""Bytes a sample costs: (per node, per strut), by file suffix (``.usd`` is written binary)."""
SAMPLE_OVERHEAD = 600
"""Bytes a sample costs beyond its arrays (its time codes, extents and the per-sample attributes of /Lattice)."""
PLAN_SHARE = 0.8
"""The share of the budget the planned samples aim at (the run may be longer than expected)."""


def struts_per_node(nodes: int) -> float:
    """E/N to expect: half the average valence, 7.7 at 100 nodes rising to 9.2 (measured 9.14 at 10^6) as the share
    of nodes at the envelope, with fewer neighbours, shrinks."""
    return 0.5 * max(9.2 - 7.05 / max(nodes, 1) ** (1.0 / 3.0), 2.0)


def sample_bytes(nodes: int, struts: float, suffix: str = ".usdc") -> float:
    """Bytes one time sample of ``nodes`` nodes and ``struts`` struts adds to a USD file of this ``suffix``."""
    per_node, per_strut = PER_SAMPLE.get(suffix.lower(), PER_SAMPLE[".usdc"])
    return per_node * nodes + per_strut * struts + SAMPLE_OVERHEAD


def envelope_bytes(envelope, suffix: str = ".usdc") -> float:
    """The static envelope mesh: 12 B a vertex and 16 B a triangle in binary (about 3 times that in text)."""
    raw = 12.0 * len(envelope.vertices) + 16.0 * len(envelope.faces)
    return raw * (3.0 if suffix.lower() == ".usda" else 1.0)




def parse_size(text: str) -> float | None:
    """``1G``, ``500M``, ``2.5GB``, ``123456`` (bytes) -> bytes; ``none``, ``0`` or ``off`` -> None (no budget)."""
    t = text.strip().lower().removesuffix("b")
    if t in ("none", "off", "0", "unlimited", ""):
        return None
    scale = {"k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}.get(t[-1:], 1.0)
    number = t[:-1] if t[-1:] in "kmgt" else t
    try:
        value = float(number) * scale
    except ValueError:
        value = float("nan")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{text!r} is not a size (e.g. 1G, 500M, or none)")
    return value


def human(n: float) -> str:
    """Bytes in words: 13 MB, 1.1 GB."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            v = n / size
            return f"{v:.2g} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{n:.0f} B"


@dataclass(frozen=True)
class UsdPlan:
    """What the USD of a run will hold, and about how large it will be."""

    suffix: str
    nodes: int
    struts: float
    """Struts a sample is planned with (:func:`struts_per_node`)."""
    expected_iterations: int
    every: int
    """Iterations between the run's samples (``output.every``)."""
    stride: int
    """Of the run's samples, every ``stride``-th is written (the last one always)."""
    samples: int
    """Time samples expected in the file."""
    sample_bytes: float
    total_bytes: float
    budget: float | None
    timeline: bool
    """False: only the envelope, the two states and the final lattice."""
    explicit: bool
    """The samples were asked for (--every / --frames): not thinned."""
    squeezed: bool = False
    """The budget leaves no room for a timeline beside the states (a huge N): the final lattice only."""

    @property
    def over_budget(self) -> bool:
        return self.budget is not None and self.total_bytes > self.budget

    def describe(self, path) -> str:
        """One line for the user, before the run."""
        what = f"{self.nodes:,} nodes, ~{self.struts:,.0f} struts"
        if not self.timeline:
            why = (f"; a sample is {human(self.sample_bytes)}, the {human(self.budget)} budget leaves no room for a "
                   "timeline (--usd-budget, --every to have one)") if self.squeezed else ""
            return (f"USD {str(path)!r}: the envelope, the two states and the final lattice ({what}): about "
                    f"{human(self.total_bytes)}{why}")
        kept = "" if self.stride == 1 else (f", 1 in {self.stride} of the run's samples kept to stay within the "
                                             f"{human(self.budget)} budget (--usd-budget, --every, --states-only)")
        line = (f"USD {str(path)!r}: about {self.samples:,} samples (every {self.every * self.stride:,} of an "
                f"expected ~{self.expected_iterations:,} iterations) of {human(self.sample_bytes)} ({what}) "
                f"and the two states: about {human(self.total_bytes)}{kept}")
        if self.over_budget:
            line += (f"; over the {human(self.budget)} budget, as --every/--frames asked (--states-only writes "
                     "the states and the final lattice only)")
        return line


def plan_usd(scene, suffix: str, *, budget: float | None = DEFAULT_BUDGET, explicit: bool = False,
             timeline: bool = True) -> UsdPlan:
    """The plan for the USD of a run of ``scene`` written as ``suffix`` (.usda/.usdc/.usd)."""
    n = scene.params.simulation.nodes
    struts = struts_per_node(n) * n
    per = sample_bytes(n, struts, suffix)
    fixed = envelope_bytes(scene.envelope, suffix) + 2 * per  # the envelope and the two states
    iterations = expected_iterations(scene)
    every = scene.params.output.every
    wanted = iterations // every + 1  # every `every` iterations, and the last one
    squeezed = False
    if not timeline:
        stride, samples = 1, 1
    elif explicit or budget is None:
        stride, samples = 1, wanted
    else:
        fits = int((PLAN_SHARE * budget - fixed) // per)  # timeline samples that fit beside the states
        if fits < 2:  # not even a first and a last sample: the states and the final lattice only
            timeline, squeezed, stride, samples = False, True, 1, 1
        elif wanted <= fits:
            stride, samples = 1, wanted
        else:  # every stride-th sample, and the last one
            stride = math.ceil(wanted / (fits - 1))
            samples = math.ceil(wanted / stride) + 1
    return UsdPlan(suffix=suffix.lower(), nodes=n, struts=struts, expected_iterations=iterations, every=every,
                   stride=stride, samples=samples, sample_bytes=per, total_bytes=fixed + samples * per, budget=budget,
                   timeline=timeline, explicit=explicit, squeezed=squeezed)
