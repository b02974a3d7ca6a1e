"""Topological measurements (thesis section 4.2, Appendix I.8-I.9): valence and counts."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from warp_lattice.lattice import Lattice


def valence_histogram(lattice: Lattice) -> np.ndarray:
    """(max_valence + 1,) int64: number of nodes of each valence 0..max (empty for no nodes)."""
    if lattice.n_nodes == 0:
        return np.zeros(0, np.int64)
    return np.bincount(lattice.valence())


def component_count(lattice: Lattice) -> int:
    """Connected components of the strut graph (an isolated node is one component)."""
    n = lattice.n_nodes
    if n == 0:
        return 0
    e = lattice.edges
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return int(connected_components(graph, directed=False)[0])


def topology_measurements(lattice: Lattice, band: tuple[int, int] = (3, 12)) -> dict:
    """Valence statistics and the Laman count of one lattice, JSON-ready.

    Args:
        band: the valence band of the generator (thesis [3, 12]).

    Returns:
        ``nodes`` N, ``springs`` E, ``laman`` 3N - 6, ``laman_excess`` E - (3N - 6),
        ``average_valence`` 2E / N, ``min_valence``, ``max_valence``, ``valence_histogram`` (list
        indexed by valence 0..max), ``valence_fractions`` (the same, normalised to sum 1),
        ``isolated`` (valence 0), ``under_connected`` (valence < band[0], isolated included),
        ``over_connected`` (valence > band[1]), ``components`` (connected components).
    """
    n, e = lattice.n_nodes, lattice.n_edges
    val = lattice.valence()
    hist = valence_histogram(lattice)
    lo, hi = band
    return {
        "nodes": n,
        "springs": e,
        "laman": 3 * n - 6,
        "laman_excess": e - (3 * n - 6),
        "average_valence": 2.0 * e / n if n else 0.0,
        "min_valence": int(val.min()) if n else 0,
        "max_valence": int(val.max()) if n else 0,
        "valence_histogram": hist.tolist(),
        "valence_fractions": (hist / n).tolist() if n else [],
        "isolated": int(np.count_nonzero(val == 0)),
        "under_connected": int(np.count_nonzero(val < lo)),
        "over_connected": int(np.count_nonzero(val > hi)),
        "components": component_count(lattice),
    }
