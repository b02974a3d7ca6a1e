"""The thesis's per-state measurements (Appendix I.8-I.9): springs, lengths, valence."""

from __future__ import annotations

import numpy as np

from warp_lattice.lattice import Lattice


def basic_measurements(lattice: Lattice) -> dict:
    """Springs, Laman count, mean length and its absolute average deviation, valence histogram.

    Returns a JSON-ready dict: ``nodes``, ``springs``, ``laman`` (3N - 6), ``laman_excess``
    (E - (3N - 6)), ``mean_length`` (scene units), ``mean_abs_deviation`` (scene units),
    ``mean_abs_deviation_pct`` (% of the mean), ``average_valence`` (2E / N),
    ``min_valence``, ``max_valence``, ``valence_histogram`` (list indexed by valence).
    """
    n, e = lattice.n_nodes, lattice.n_edges
    lengths = lattice.lengths()
    mean = float(lengths.mean()) if e else 0.0
    dev = float(np.abs(lengths - mean).mean()) if e else 0.0
    return measures_of(n, e, mean, dev, lattice.valence())


def measures_of(n: int, e: int, mean: float, dev: float, valence: np.ndarray) -> dict:
    """:func:`basic_measurements`' dict from its parts: N, E, the mean length and its mean absolute deviation (scene
    units) and the (N,) valences (where a sample measured them on the device, ``engine/stepper_views.py``)."""
    return {
        "nodes": n,
        "springs": e,
        "laman": 3 * n - 6,
        "laman_excess": e - (3 * n - 6),
        "mean_length": mean,
        "mean_abs_deviation": dev,
        "mean_abs_deviation_pct": 100.0 * dev / mean if mean > 0 else 0.0,
        "average_valence": 2.0 * e / n if n else 0.0,
        "min_valence": int(valence.min()) if n else 0,
        "max_valence": int(valence.max()) if n else 0,
        "valence_histogram": np.bincount(valence).tolist() if n else [],
    }
