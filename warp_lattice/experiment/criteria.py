"""The criteria the statements are checked by: the thresholds (module constants), the verdict, and the shared
measures (trends, fits, comparisons with a reference, halves of the counts). The conventions are in
:mod:`warp_lattice.experiment.statements`'s docstring."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from warp_lattice.experiment.dataset import Dataset

AFTER, BEFORE = "after_compression", "before_compression"
MIN_COUNTS = 5
TREND_RHO = 0.7
WEAK_TREND_RHO = 0.5
MAJORITY = 0.75
LARGE_N = 100
LINEAR_R2 = 0.98
LOG_R2 = 0.8
MARGINAL = 0.05
"""'Marginally greater': a median relative increase in (0, 5 %]."""
RATIO_TOLERANCE = 0.10
"""'Converging to 1.5': the mean over counts >= LARGE_N within 10 % of 1.5."""
REFERENCE_RATIO_TOLERANCE = 0.15
CORRELATION_MATCH = 0.8

THESIS_CORRELATION = np.array([
    [1.0000, 0.9984, -0.7538, -0.4256, 0.8458, 0.9860, 0.9134, 0.6568, 0.0431],
    [0.9984, 1.0000, -0.7247, -0.4101, 0.8340, 0.9798, 0.8966, 0.6659, 0.0354],
    [-0.7538, -0.7247, 1.0000, 0.4690, -0.8918, -0.7935, -0.9005, -0.2757, -0.0783],
    [-0.4256, -0.4101, 0.4690, 1.0000, -0.2785, -0.4439, -0.4462, -0.4330, 0.2621],
    [0.8458, 0.8340, -0.8918, -0.2785, 1.0000, 0.8602, 0.8808, 0.3262, 0.1515],
    [0.9860, 0.9798, -0.7935, -0.4439, 0.8602, 1.0000, 0.9339, 0.6622, 0.0811],
    [0.9134, 0.8966, -0.9005, -0.4462, 0.8808, 0.9339, 1.0000, 0.5105, 0.1316],
    [0.6568, 0.6659, -0.2757, -0.4330, 0.3262, 0.6622, 0.5105, 1.0000, -0.0678],
    [0.0431, 0.0354, -0.0783, 0.2621, 0.1515, 0.0811, 0.1316, -0.0678, 1.0000],
])
"""Figure 32 of the thesis (rows and columns in the order of :data:`.dataset.CORRELATION_COLUMNS`)."""

THESIS_PRINTED_GOOD = (6, 6, 5, 0, 5, 6, 6, 3, 0)
"""The "(k/8)" the thesis prints beside each row of figure 32. Counted from its own values at
|r| > 0.7 they are 5, 5, 5, 0, 5, 5, 5, 0, 0: the printed counts of Nodes, Connections, Strain,
Node Displ. and Centroid Displ. do not follow from the table (most would at about 0.65). The
checks here count from the values."""


@dataclass(frozen=True)
class Verdict:
    key: str
    figure: str
    claim: str
    """The thesis's statement (quoted or closely paraphrased)."""
    measured: str
    """What this reproduction's data give."""
    verdict: str
    """``agrees``, ``differs`` or ``not testable``."""
    criterion: str
    why: str = ""
    """Where it differs: the class of the difference and the experiment that shows it (:mod:`.explanations`)."""


class _Untestable(Exception):
    pass


def _need(ok: bool, why: str) -> None:
    if not ok:
        raise _Untestable(why)


def _valid(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def _rho(x, y) -> float:
    from scipy.stats import spearmanr

    x, y = _valid(np.asarray(x, float), np.asarray(y, float))
    _need(len(x) >= MIN_COUNTS, f"fewer than {MIN_COUNTS} node counts with data")
    _need(np.ptp(y) > 0, "the values do not vary")
    return float(spearmanr(x, y).statistic)


def _fit(x, y) -> tuple[float, float, float]:
    """Least-squares y = a + b x: (a, b, R^2)."""
    x, y = _valid(np.asarray(x, float), np.asarray(y, float))
    _need(len(x) >= MIN_COUNTS, f"fewer than {MIN_COUNTS} node counts with data")
    b, a = np.polyfit(x, y, 1)
    ss = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(((y - (a + b * x)) ** 2).sum()) / ss if ss > 0 else 1.0
    return float(a), float(b), r2


def _interp_ref(ds: Dataset, kind: str, column: str, at: np.ndarray) -> np.ndarray:
    rn, rv = _valid(*ds.ref_series(kind, column))
    out = np.full(len(at), np.nan)
    if len(rn) >= 2:
        inside = (at >= rn.min()) & (at <= rn.max())
        out[inside] = np.interp(at[inside], rn, rv)
    return out


def _share(mask: np.ndarray) -> float:
    return float(mask.mean()) if len(mask) else math.nan


def _compare(ds: Dataset, column: str, test: Callable[[np.ndarray, dict], np.ndarray], kinds: tuple[str, ...],
             state: str = AFTER) -> tuple[float, int]:
    """Share of the counts (inside every reference's range) where ``test(gen, refs)`` holds."""
    _need(bool(ds.references), "no engineered references (the envelope is not a cube)")
    n, g = ds.mean_series(state, column)
    refs = {k: _interp_ref(ds, k, column, n) for k in kinds}
    ok = np.isfinite(g) & np.all([np.isfinite(v) for v in refs.values()], axis=0)
    _need(int(ok.sum()) >= 3, "fewer than 3 node counts inside the references' range")
    return _share(test(g[ok], {k: v[ok] for k, v in refs.items()})), int(ok.sum())


def _halves(n: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    n, v = _valid(n, v)
    _need(len(np.unique(n)) >= 6, "fewer than 6 node counts")
    med = np.median(n)
    lo, hi = v[n <= med], v[n > med]
    _need(len(lo) > 0 and len(hi) > 0, "cannot split the counts in halves")
    return float(lo.mean()), float(hi.mean())


def _paired(ds: Dataset, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(before, after) per-count means of ``column`` at the counts where both are known (at least 3)."""
    nb, b = ds.mean_series(BEFORE, column)
    na, a = ds.mean_series(AFTER, column)
    before = dict(zip(nb.tolist(), b.tolist(), strict=True))
    pairs = [(before[n], v) for n, v in zip(na.tolist(), a.tolist(), strict=True)
             if n in before and math.isfinite(before[n]) and math.isfinite(v)]
    _need(len(pairs) >= 3, "fewer than 3 counts with both states")
    arr = np.array(pairs, float)
    return arr[:, 0], arr[:, 1]


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


# -- the statements --------------------------------------------------------------------------
