"""The experiment's numbers in one place, for the figures, the statements and the report.

Built once from the store (:func:`load_dataset`): the run rows, the per-count means, the logs,
the engineered references, the packing threshold, the valence PCA (before and after
compression) and the correlation matrix of figure 32.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from warp_lattice.analysis.population import correlation_matrix, valence_pca
from warp_lattice.experiment.aggregate import log_rows, mean_rows, run_rows
from warp_lattice.experiment.record import STATES

CORRELATION_COLUMNS: tuple[tuple[str, str], ...] = (
    ("Nodes", "nodes"), ("Connections", "springs"), ("Mean Length", "mean_length"),
    ("Deviation", "mean_abs_deviation_pct"), ("Valence", "average_valence"), ("Strain", "strain_pct"),
    ("Displ.", "displacement"), ("Centroid Displ.", "centroid_displacement"),
    ("Compr./Tens. Ratio", "compression_tension_ratio"),
)
"""Figure 32's measurements (thesis label, column), over the per-count means after compression."""

GOOD_CORRELATION = 0.7
"""Figure 32: "a good correlation is accepted as one that is more than 0.7 or less than -0.7"."""


@dataclass
class Dataset:
    """Everything the figures and the report read."""

    runs: list[dict]
    means: list[dict]
    logs: dict[tuple[int, int], list[dict]]
    """(nodes, seed) -> log rows (iteration order)."""
    references: list[dict] = field(default_factory=list)
    threshold: dict | None = None
    records: list[dict] = field(default_factory=list)
    manifest: dict = field(default_factory=dict)
    pca: dict[str, dict] = field(default_factory=dict)
    correlation: dict | None = None

    # -- selections -----------------------------------------------------------------------
    @property
    def counts(self) -> list[int]:
        return sorted({int(r["nodes"]) for r in self.runs})

    @property
    def seeds(self) -> list[int]:
        return sorted({int(r["seed"]) for r in self.runs})

    def mean_series(self, state: str, column: str) -> tuple[np.ndarray, np.ndarray]:
        """(nodes, per-count mean of ``column``) of ``state``, NaN where missing."""
        rows = [r for r in self.means if r["state"] == state]
        return (np.array([r["nodes"] for r in rows], float), np.array([_f(r.get(column)) for r in rows], float))

    def run_series(self, state: str, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(nodes, seed, value) of every run of ``state``."""
        rows = [r for r in self.runs if r["state"] == state]
        return (np.array([r["nodes"] for r in rows], float), np.array([r["seed"] for r in rows], float),
                np.array([_f(r.get(column)) for r in rows], float))

    def ref_series(self, kind: str, column: str) -> tuple[np.ndarray, np.ndarray]:
        rows = sorted((r for r in self.references if r["kind"] == kind), key=lambda r: r["nodes"])
        return np.array([r["nodes"] for r in rows], float), np.array([_f(r.get(column)) for r in rows], float)

    def mean_histograms(self, state: str) -> tuple[list[int], np.ndarray]:
        """Counts and the (C, V+1) mean valence histograms (mean nodes per valence over the seeds)."""
        rows = [r for r in self.means if r["state"] == state]
        width = max((int(k.split("_")[1]) + 1 for r in rows for k in r if k.startswith("valence_")), default=0)
        h = np.array([[_f(r.get(f"valence_{v}"), 0.0) for v in range(width)] for r in rows], float)
        return [int(r["nodes"]) for r in rows], h.reshape(len(rows), width)


def _f(v, default=math.nan) -> float:
    if v is None or isinstance(v, str):
        return default
    try:
        x = float(v)
    except (TypeError, ValueError):
        return default
    return x if math.isfinite(x) else default


def build_dataset(records: Sequence[Mapping], references: Sequence[Mapping] = (), threshold: dict | None = None,
                  manifest: Mapping | None = None) -> Dataset:
    """A :class:`Dataset` from run records (and references): tables, PCA, correlations."""
    records = list(records)
    runs = run_rows(records)
    means = mean_rows(runs)
    logs: dict[tuple[int, int], list[dict]] = {}
    for row in log_rows(records):
        logs.setdefault((int(row["nodes"]), int(row["seed"])), []).append(row)
    ds = Dataset(runs, means, logs, list(references), threshold, records, dict(manifest or {}))
    for state in STATES:
        counts, hist = ds.mean_histograms(state)
        if len(counts) >= 2 and hist.size:
            p = valence_pca(hist)
            ds.pca[state] = {"counts": counts, **p}
    after = [r for r in means if r["state"] == "after_compression"]
    if len(after) >= 3:
        cols = [c for _, c in CORRELATION_COLUMNS]
        c = correlation_matrix([{k: r.get(k) for k in cols} for r in after], names=cols)
        c["labels"] = [label for label, _ in CORRELATION_COLUMNS]
        ds.correlation = c
    return ds


def good_counts(matrix: np.ndarray) -> np.ndarray:
    """Per measurement: how many *other* measurements it correlates well with (|r| > 0.7)."""
    m = np.abs(np.nan_to_num(np.asarray(matrix, float), nan=0.0)) > GOOD_CORRELATION
    np.fill_diagonal(m, False)
    return m.sum(axis=1)
