"""Across a population of lattices: valence-distribution PCA and measurement correlations (figure 32)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

THESIS_KEYS = (
    "geometry.nodes",
    "geometry.springs",
    "geometry.mean_length",
    "geometry.mean_abs_deviation_pct",
    "topology.average_valence",
)
"""The geometric and topological columns of the thesis's correlation matrix (figure 32); the
structural ones are the numeric scalars of the ``structure_dynamic`` section, when present."""


def valence_matrix(histograms: Sequence[Sequence[float]], normalise: bool = True) -> np.ndarray:
    """(L, V + 1) float64: one row per lattice, column v = nodes of valence v (0..V, the largest).

    Histograms of different lengths are padded with zeros; ``normalise`` divides each row by its
    sum (fractions of nodes; an all-zero row stays zero).
    """
    rows = [np.asarray(h, dtype=np.float64).ravel() for h in histograms]
    width = max((len(r) for r in rows), default=0)
    out = np.zeros((len(rows), width))
    for k, r in enumerate(rows):
        out[k, : len(r)] = r
    if normalise and len(out):
        total = out.sum(axis=1, keepdims=True)
        out = np.divide(out, total, out=np.zeros_like(out), where=total > 0)
    return out


def valence_pca(histograms: Sequence[Sequence[float]], n_components: int | None = None,
                normalise: bool = True) -> dict:
    """Principal components of valence distributions (rows = lattices, columns = valence 0..max).

    Centred PCA by SVD of the (L, V + 1) :func:`valence_matrix`. Each component's sign is fixed so
    that its largest-magnitude loading is positive.

    Returns:
        ``valences`` (V + 1,) int, ``mean`` (V + 1,), ``components`` (k, V + 1) unit rows,
        ``explained_variance`` (k,) (sample variance, divisor L - 1), ``explained_variance_ratio``
        (k,), ``scores`` (L, k) (centred rows projected on the components); numpy arrays.
        ``k = min(L, V + 1)`` unless ``n_components`` is smaller.
    """
    x = valence_matrix(histograms, normalise)
    n, width = x.shape
    if n == 0 or width == 0:
        raise ValueError("valence PCA needs at least one non-empty histogram")
    mean = x.mean(axis=0)
    u, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    k = len(s) if n_components is None else min(int(n_components), len(s))
    u, s, vt = u[:, :k], s[:k], vt[:k]
    sign = np.sign(vt[np.arange(k), np.argmax(np.abs(vt), axis=1)])
    sign[sign == 0] = 1.0
    vt, u = vt * sign[:, None], u * sign[None, :]
    var = s**2 / max(n - 1, 1)
    total = float(np.linalg.norm(x - mean) ** 2)
    ratio = s**2 / total if total > 0 else np.zeros(k)
    return {"valences": np.arange(width), "mean": mean, "components": vt, "explained_variance": var,
            "explained_variance_ratio": ratio, "scores": u * s}


def correlation_matrix(rows: Sequence[Mapping[str, float]] | np.ndarray, names: Sequence[str] | None = None,
                       min_pairs: int = 3) -> dict:
    """Pearson correlations of measurement columns across lattices, pairwise-complete (NaN-safe).

    Args:
        rows: one mapping name -> value per lattice (missing, None or non-finite values are
            skipped pairwise), or an (L, M) array with ``names``.
        names: column names; for mappings, the columns to use (default: every name seen, in first
            appearance order).
        min_pairs: fewer common finite observations than this give NaN.

    Returns:
        ``names`` (M,) list, ``matrix`` (M, M) float64 (NaN where undefined, e.g. a constant
        column), ``pairs`` (M, M) int64 (observations used per entry).
    """
    if isinstance(rows, np.ndarray):
        x = np.asarray(rows, dtype=np.float64)
        if x.ndim != 2:
            raise ValueError("correlation rows must be a 2-D array (lattices x measurements)")
        cols = list(names) if names is not None else [f"m{k}" for k in range(x.shape[1])]
        if len(cols) != x.shape[1]:
            raise ValueError(f"{len(cols)} names for {x.shape[1]} columns")
    else:
        cols = list(names) if names is not None else list(dict.fromkeys(k for r in rows for k in r))
        x = np.array([[_number(r.get(c)) for c in cols] for r in rows], dtype=np.float64).reshape(len(rows), len(cols))
    w = np.isfinite(x).astype(np.float64)
    x0 = np.where(w > 0, x, 0.0)
    n = w.T @ w
    s_i, s_j = x0.T @ w, w.T @ x0
    s_ii, s_jj = (x0**2).T @ w, w.T @ (x0**2)
    s_ij = x0.T @ x0
    with np.errstate(divide="ignore", invalid="ignore"):
        cov = s_ij - s_i * s_j / n
        var_i, var_j = s_ii - s_i**2 / n, s_jj - s_j**2 / n
        scale = np.maximum(np.abs(s_ii), np.abs(s_jj)) * 1e-12
        r = cov / np.sqrt(var_i * var_j)
    bad = (n < min_pairs) | (var_i <= scale) | (var_j <= scale) | ~np.isfinite(r)
    r = np.where(bad, np.nan, np.clip(r, -1.0, 1.0))
    return {"names": cols, "matrix": r, "pairs": n.astype(np.int64)}


def _number(v) -> float:
    if v is None or isinstance(v, bool):
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def flatten_scalars(analysis: Mapping, prefix: str = "") -> dict[str, float]:
    """Numeric scalars of a nested analysis dict, keyed by dotted path (``geometry.mean_length``).

    Lists, strings and booleans are left out; None becomes NaN.
    """
    out: dict[str, float] = {}
    for key, value in analysis.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_scalars(value, f"{path}."))
        elif value is None:
            out[path] = math.nan
        elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
            out[path] = float(value)
    return out


def measurement_rows(analyses: Sequence[Mapping], keys: Sequence[str] | None = None) -> tuple[list[str], list[dict]]:
    """Rows for :func:`correlation_matrix` from :func:`~warp_lattice.analysis.summary.analyze_lattice` dicts.

    ``keys`` default: :data:`THESIS_KEYS` plus every numeric scalar of ``structure_dynamic``
    seen in any analysis (figure 32's columns). Returns (names, rows).
    """
    flat = [flatten_scalars(a) for a in analyses]
    if keys is None:
        structural = dict.fromkeys(k for f in flat for k in f if k.startswith("structure_dynamic."))
        keys = [*THESIS_KEYS, *structural]
    names = list(keys)
    return names, [{k: f.get(k, math.nan) for k in names} for f in flat]
