"""Geometric measurements (thesis section 4.1): strut lengths and node spacing.

All lengths are in scene units; percentages are of the mean strut length unless stated.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from warp_lattice.lattice import Lattice


def length_histogram(lengths: np.ndarray, bins: int = 20) -> dict:
    """Histogram of (E,) strut lengths: ``counts`` (bins,) and ``edges`` (bins + 1,), scene units.

    The range is [min, max] of the lengths (a unit-width range around the value when all are
    equal, so that a perfect lattice gives one full bin in the middle).
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    if len(lengths) == 0:
        return {"counts": [], "edges": []}
    lo, hi = float(lengths.min()), float(lengths.max())
    if hi - lo <= 1e-12 * max(abs(hi), 1.0):
        half = 0.5 * max(abs(hi) * 1e-3, 1e-12)
        lo, hi = lo - half, hi + half
    counts, edges = np.histogram(lengths, bins=bins, range=(lo, hi))
    return {"counts": counts.tolist(), "edges": edges.tolist()}


def nearest_neighbour_distances(positions: np.ndarray) -> np.ndarray:
    """(N,) float64: each node's distance to its nearest other node (cKDTree); empty below 2 nodes."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(positions) < 2:
        return np.zeros(0)
    dist, _ = cKDTree(positions).query(positions, k=2)
    return dist[:, 1]


def _spread(values: np.ndarray) -> dict:
    if len(values) == 0:
        return {"mean": None, "mean_abs_deviation": None, "mean_abs_deviation_pct": None, "min": None,
                "max": None, "std": None}
    mean = float(values.mean())
    dev = float(np.abs(values - mean).mean())
    return {"mean": mean, "mean_abs_deviation": dev, "mean_abs_deviation_pct": 100.0 * dev / mean if mean > 0 else 0.0,
            "min": float(values.min()), "max": float(values.max()), "std": float(values.std())}


def geometry_measurements(lattice: Lattice, bins: int = 20) -> dict:
    """Springs, strut lengths and node spacing of one lattice, JSON-ready.

    Returns:
        ``nodes``, ``springs`` (E); ``mean_length``, ``mean_abs_deviation`` (absolute average
        deviation from the mean, scene units), ``mean_abs_deviation_pct`` (% of the mean),
        ``min_length``, ``max_length``, ``std_length``; ``length_histogram`` ({counts, edges},
        ``bins`` bins); ``nearest_neighbour``: each node's distance to its nearest node: ``mean``,
        ``mean_abs_deviation``, ``mean_abs_deviation_pct``, ``min`` (the smallest node distance),
        ``max``, ``std`` and ``histogram``. Values are None where undefined (no struts, < 2 nodes).
    """
    lengths = lattice.lengths()
    s = _spread(lengths)
    nn = nearest_neighbour_distances(lattice.positions)
    return {
        "nodes": lattice.n_nodes,
        "springs": lattice.n_edges,
        "mean_length": s["mean"],
        "mean_abs_deviation": s["mean_abs_deviation"],
        "mean_abs_deviation_pct": s["mean_abs_deviation_pct"],
        "min_length": s["min"],
        "max_length": s["max"],
        "std_length": s["std"],
        "length_histogram": length_histogram(lengths, bins),
        "nearest_neighbour": {**_spread(nn), "histogram": length_histogram(nn, bins)},
    }
