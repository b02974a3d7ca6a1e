"""The thesis's statements about figures 13-32, each checked against the data by an explicit criterion.

Every check returns a :class:`Verdict`: ``agrees`` where the criterion holds, ``differs``
where it does not, ``not testable`` where the data cannot decide it (too few node counts or
seeds, no references, no counts in the range the statement is about). The criteria are
written out in each verdict and in the report; the thresholds are the module constants below.
Unless a statement says otherwise it is checked on the per-count means (the mean of the seeds,
the thesis's "population members") in the after-compression state.

Shared conventions:

* *trend*: Spearman's rank correlation rho of the quantity against N; "increases" is
  rho >= :data:`TREND_RHO`, "decreases" rho <= -:data:`TREND_RHO` (weak claims such as "appears
  to be decreasing" use :data:`WEAK_TREND_RHO`); at least :data:`MIN_COUNTS` counts.
* *compared with a reference*: the reference's values are interpolated linearly in N between its
  lattices (no extrapolation: counts outside its range are left out); "above" / "below" means
  at at least :data:`MAJORITY` of the counts compared.
* *for higher N*: the counts >= :data:`LARGE_N` (at least 2 of them).
* *lower vs upper half*: counts split at their median.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from warp_lattice.experiment.criteria import (  # noqa: F401  (the thresholds and the verdict, imported from here)
    AFTER,
    BEFORE,
    CORRELATION_MATCH,
    LARGE_N,
    LINEAR_R2,
    LOG_R2,
    MAJORITY,
    MARGINAL,
    MIN_COUNTS,
    RATIO_TOLERANCE,
    REFERENCE_RATIO_TOLERANCE,
    THESIS_CORRELATION,
    THESIS_PRINTED_GOOD,
    TREND_RHO,
    WEAK_TREND_RHO,
    Verdict,
    _compare,
    _fit,
    _halves,
    _interp_ref,
    _need,
    _paired,
    _pct,
    _rho,
    _share,
    _Untestable,
    _valid,
)
from warp_lattice.experiment.dataset import CORRELATION_COLUMNS, GOOD_CORRELATION, Dataset, good_counts
from warp_lattice.experiment.explanations import why


def laman(ds: Dataset):
    rows = [r for r in ds.runs if r.get("laman_excess") is not None]
    _need(bool(rows), "no runs")
    worst = min(rows, key=lambda r: r["laman_excess"])
    above = sum(r["laman_excess"] > 0 for r in rows)
    low = sorted({int(r["nodes"]) for r in rows if r["laman_excess"] <= 0})
    where = (f"; E <= 3N-6 in some run at N = {', '.join(map(str, low[:12]))}{' ...' if len(low) > 12 else ''}"
             if low else "")
    return (f"{above} of {len(rows)} run states have E > 3N-6; smallest E-(3N-6) = {worst['laman_excess']:+d} "
            f"({worst['nodes']} nodes, seed {worst['seed']}, {worst['state'].replace('_', ' ')}){where}",
            above == len(rows))


def connections_linear(ds: Dataset):
    a, b, r2 = _fit(*ds.mean_series(AFTER, "springs"))
    return f"mean connections = {a:.1f} + {b:.3f} N, R^2 = {r2:.4f}", r2 >= LINEAR_R2


def connections_between(ds: Dataset):
    _need(bool(ds.references), "no engineered references")
    _, slope, _ = _fit(*ds.mean_series(AFTER, "springs"))
    top = max(ds.counts)
    slopes = {}
    for k in ("fcc", "hcp", "scp"):
        rn, rv = _valid(*ds.ref_series(k, "springs"))
        keep = rn <= top
        _need(int(keep.sum()) >= 2, f"fewer than 2 {k.upper()} lattices up to {top} nodes")
        slopes[k] = float(np.polyfit(rn[keep], rv[keep], 1)[0])
    text = (f"slope of connections over N: generated {slope:.3f}, FCC {slopes['fcc']:.3f}, HCP {slopes['hcp']:.3f}, "
            f"SCP {slopes['scp']:.3f}")
    return text, slopes["scp"] < slope < min(slopes["fcc"], slopes["hcp"])


def length_decreases(ds: Dataset):
    rho = _rho(*ds.mean_series(AFTER, "mean_length"))
    return f"Spearman rho(N, mean length) = {rho:.2f}", rho <= -TREND_RHO


def length_after_marginally_greater(ds: Dataset):
    b, a = _paired(ds, "mean_length")
    rel = (a - b) / b
    med = float(np.median(rel))
    return (f"median (after - before) / before = {100 * med:+.2f} % over {len(rel)} counts "
            f"(after > before at {_pct(float((rel > 0).mean()))})", 0 < med <= MARGINAL)


def length_above_engineered(ds: Dataset):
    share, k = _compare(ds, "mean_length", lambda g, r: (g > r["fcc"]) & (g > r["hcp"]), ("fcc", "hcp"))
    return f"generated mean length above both FCC and HCP at {_pct(share)} of {k} counts", share >= MAJORITY


def deviation_spread_narrows(ds: Dataset):
    _need(len(ds.seeds) >= 2, "fewer than 2 seeds: no spread across runs")
    parts, ok = [], True
    for state in (BEFORE, AFTER):
        rows = [r for r in ds.means if r["state"] == state]
        spread = {}
        for r in ds.runs:
            if r["state"] == state and r.get("mean_abs_deviation_pct") is not None:
                spread.setdefault(r["nodes"], []).append(r["mean_abs_deviation_pct"])
        n = np.array([r["nodes"] for r in rows], float)
        v = np.array([np.ptp(spread[r["nodes"]]) if len(spread.get(r["nodes"], [])) >= 2 else np.nan for r in rows])
        lo, hi = _halves(n, v)
        parts.append(f"{state.split('_')[0]}: {lo:.2f} -> {hi:.2f} points")
        ok = ok and hi < lo
    return "seed spread (max - min) of deviation %, lower -> upper half of the counts: " + "; ".join(parts), ok


def deviation_up_after(ds: Dataset):
    b, a = _paired(ds, "mean_abs_deviation_pct")
    share = float((a > b).mean())
    return (f"after > before at {_pct(share)} of {len(a)} counts; mean change {(a - b).mean():+.2f} points "
            f"(mean before {b.mean():.2f} %, after {a.mean():.2f} %)", share > 0.5)


def deviation_decreases(ds: Dataset):
    rho = _rho(*ds.mean_series(AFTER, "mean_abs_deviation_pct"))
    return f"Spearman rho(N, deviation %) = {rho:.2f}", rho <= -WEAK_TREND_RHO


def valence_logarithmic(ds: Dataset):
    n, v = ds.mean_series(AFTER, "average_valence")
    a, b, r2 = _fit(np.log(n), v)
    return f"average valence = {a:.2f} + {b:.2f} ln N, R^2 = {r2:.3f}", b > 0 and r2 >= LOG_R2


def valence_below_8(ds: Dataset):
    n, v = _valid(*ds.mean_series(AFTER, "average_valence"))
    big = n >= LARGE_N
    _need(int(big.sum()) >= 2, f"fewer than 2 counts >= {LARGE_N}")
    m = float(v[big].mean())
    return (f"mean average valence over the {int(big.sum())} counts >= {LARGE_N}: {m:.2f} "
            f"(largest count {int(n.max())}: {v[np.argmax(n)]:.2f})", 7.0 <= m < 8.0)


def valence_between(ds: Dataset):
    share, k = _compare(ds, "average_valence",
                        lambda g, r: (r["scp"] < g) & (g < np.minimum(r["fcc"], r["hcp"])), ("fcc", "hcp", "scp"))
    return f"SCP < generated < FCC, HCP at {_pct(share)} of {k} counts", share >= MAJORITY


def valence_closer_for_large(ds: Dataset):
    _need(bool(ds.references), "no engineered references")
    n, g = ds.mean_series(AFTER, "average_valence")
    ref = np.minimum(_interp_ref(ds, "fcc", "average_valence", n), _interp_ref(ds, "hcp", "average_valence", n))
    lo, hi = _halves(n, np.abs(ref - g) / ref)
    return f"|gap| to min(FCC, HCP), lower -> upper half of the counts: {_pct(lo)} -> {_pct(hi)} of it", hi < lo


def eight_is_cube(ds: Dataset):
    rows = [r for r in ds.runs if r["nodes"] == 8 and r["state"] == AFTER]
    _need(bool(rows), "no 8-node runs")
    cube = [r for r in rows if r["springs"] == 12 and r.get("valence_3") == 8 and r["mean_abs_deviation_pct"] < 1.0]
    return (f"{len(cube)} of {len(rows)} 8-node runs end with 12 struts, every valence 3, deviation < 1 % "
            f"(average valence {np.mean([r['average_valence'] for r in rows]):.2f}; SCP 3.00)", len(cube) == len(rows))


def near_27_is_scp(ds: Dataset):
    n, v = ds.mean_series(AFTER, "average_valence")
    _need(27 in n, "no 27-node runs")
    scp = 4.0  # the 3x3x3 grid: 54 struts, 27 nodes
    g = float(v[n == 27][0])
    return f"average valence at 27 nodes {g:.2f}, SCP {scp:.2f}", abs(g - scp) <= 0.1 * scp


def pca_axes(ds: Dataset):
    p = ds.pca.get(AFTER)
    _need(p is not None and len(p["counts"]) >= MIN_COUNTS, f"fewer than {MIN_COUNTS} node counts")
    comps = np.asarray(p["components"])
    _need(len(comps) >= 2, "fewer than 2 principal components")
    v1, v2 = int(np.argmax(np.abs(comps[0]))), int(np.argmax(np.abs(comps[1])))
    ratio = np.asarray(p["explained_variance_ratio"])
    return (f"PC1 ({_pct(ratio[0])} of the variance) loads most on valence {v1}, PC2 ({_pct(ratio[1])}) "
            f"on valence {v2}", v1 in (7, 8, 9) and v2 in (4, 5, 6))


def strain_increases(ds: Dataset):
    rho = _rho(*ds.mean_series(AFTER, "strain_pct"))
    parts, ok = [f"generated {rho:.2f}"], rho >= TREND_RHO
    for k in ("fcc", "hcp", "scp"):
        rn, rv = _valid(*ds.ref_series(k, "strain_pct"))
        rn, rv = rn[rn <= max(ds.counts)], rv[rn <= max(ds.counts)]
        if len(rn) >= 3:
            from scipy.stats import spearmanr

            r = float(spearmanr(rn, rv).statistic)
            parts.append(f"{k.upper()} {r:.2f}")
            ok = ok and r >= TREND_RHO
    return "Spearman rho(N, mean |strain|): " + ", ".join(parts), ok


def strain_between(ds: Dataset):
    share, k = _compare(ds, "strain_pct", lambda g, r: (np.maximum(r["hcp"], r["scp"]) < g) & (g < r["fcc"]),
                        ("fcc", "hcp", "scp"))
    return f"HCP, SCP < generated < FCC (mean |strain|) at {_pct(share)} of {k} counts", share >= MAJORITY


def strain_per_node_best(ds: Dataset):
    share, k = _compare(ds, "strain_per_node_pct",
                        lambda g, r: g < np.minimum(np.minimum(r["fcc"], r["hcp"]), r["scp"]), ("fcc", "hcp", "scp"))
    return f"generated strain / N below all three references at {_pct(share)} of {k} counts", share >= MAJORITY


def displacement_greater(ds: Dataset):
    share, k = _compare(ds, "displacement",
                        lambda g, r: g > np.maximum(np.maximum(r["fcc"], r["hcp"]), r["scp"]), ("fcc", "hcp", "scp"))
    return f"generated mean node displacement above all three references at {_pct(share)} of {k} counts", \
        share >= MAJORITY


def centroid_better_after(ds: Dataset):
    b, a = _paired(ds, "centroid_displacement")
    share = float((a < b).mean())
    return (f"centroid displacement after < before at {_pct(share)} of {len(a)} counts "
            f"(mean before {b.mean():.3g}, after {a.mean():.3g})", share > 0.5)


def ratio_to_1_5(ds: Dataset):
    n, v = _valid(*ds.mean_series(AFTER, "compression_tension_ratio"))
    big = n >= LARGE_N
    _need(int(big.sum()) >= 2, f"fewer than 2 counts >= {LARGE_N}")
    m = float(v[big].mean())
    return (f"mean compressed/tensioned ratio over the {int(big.sum())} counts >= {LARGE_N}: {m:.2f} "
            f"(all counts: {v.mean():.2f})", abs(m - 1.5) <= RATIO_TOLERANCE * 1.5)


def ratio_spread_narrows(ds: Dataset):
    _need(len(ds.seeds) >= 2, "fewer than 2 seeds: no spread across runs")
    n, s = ds.mean_series(AFTER, "compression_tension_ratio_std")
    lo, hi = _halves(n, s)
    return f"seed std of the ratio, lower -> upper half of the counts: {lo:.3f} -> {hi:.3f}", hi < lo


def reference_ratios(ds: Dataset):
    _need(bool(ds.references), "no engineered references")
    out, ok = [], True
    for kind, target in (("fcc", 1.75), ("hcp", 0.95)):
        rn, rv = _valid(*ds.ref_series(kind, "compression_tension_ratio"))
        big = rn >= LARGE_N
        _need(int(big.sum()) >= 1, f"no {kind.upper()} lattice with >= {LARGE_N} nodes")
        m = float(rv[big].mean())
        out.append(f"{kind.upper()} {m:.2f} (thesis {target})")
        ok = ok and abs(m - target) <= REFERENCE_RATIO_TOLERANCE * target
    return f"mean ratio of the references with >= {LARGE_N} nodes: " + ", ".join(out), ok


def ratio_between(ds: Dataset):
    share, k = _compare(ds, "compression_tension_ratio",
                        lambda g, r: (np.minimum(r["fcc"], r["hcp"]) < g) & (g < np.maximum(r["fcc"], r["hcp"])),
                        ("fcc", "hcp"))
    return f"generated ratio between HCP's and FCC's at {_pct(share)} of {k} counts", share >= MAJORITY


def _corr(ds: Dataset) -> tuple[np.ndarray, list[str]]:
    _need(ds.correlation is not None and len(ds.counts) >= MIN_COUNTS, f"fewer than {MIN_COUNTS} node counts")
    return np.asarray(ds.correlation["matrix"], float), list(ds.correlation["labels"])


def nodes_most_correlated(ds: Dataset):
    m, labels = _corr(ds)
    g = good_counts(m)
    best = int(g.max())
    return (f"Nodes correlates well with {int(g[0])}/8; the most of any measurement is {best}/8 "
            f"({', '.join(label for label, c in zip(labels, g, strict=True) if c == best)})", int(g[0]) == best)


def ratio_uncorrelated(ds: Dataset):
    m, labels = _corr(ds)
    g = good_counts(m)
    return f"Compr./Tens. Ratio correlates well with {int(g[-1])}/8", int(g[-1]) == 0


def correlation_pattern(ds: Dataset):
    m, _ = _corr(ds)
    iu = np.triu_indices(len(CORRELATION_COLUMNS), 1)
    ours = np.abs(np.nan_to_num(m[iu], nan=0.0)) > GOOD_CORRELATION
    theirs = np.abs(THESIS_CORRELATION[iu]) > GOOD_CORRELATION
    share = float((ours == theirs).mean())
    undefined = int(np.isnan(m[iu]).sum())
    extra = f" ({undefined} undefined, counted as not good)" if undefined else ""
    return (f"{int((ours == theirs).sum())} of {len(ours)} pairs classified alike (good |r| > 0.7 or not){extra}",
            share >= CORRELATION_MATCH)


def high_valence_rare(ds: Dataset):
    rows = [r for r in ds.runs if r["state"] == AFTER]
    _need(bool(rows), "no runs")
    total = sum(r["nodes"] for r in rows)
    high = sum(sum(r.get(f"valence_{v}", 0) or 0 for v in (10, 11, 12)) for r in rows)
    twelve = sum(r.get("valence_12", 0) or 0 for r in rows)
    share = high / total
    return (f"{100 * share:.1f} % of all nodes have valence 10-12 ({twelve} of {total} nodes valence 12)",
            share < 0.10)


STATEMENTS: tuple[tuple[str, str, str, str, Callable], ...] = (
    ("laman", "16", "The generated topologies have, in all cases, more connections than the Laman condition E = 3N-6.",
     "every run, both states: E > 3N-6", laman),
    ("connections_linear", "16", "The number of connections seems to increase linearly with the number of nodes.",
     f"straight-line fit of the mean connections on N, R^2 >= {LINEAR_R2}", connections_linear),
    ("connections_between", "16", "The trendline of connections over nodes is contained between the FCC/HCP and "
     "the SCP trendlines.", "fitted slope: SCP < generated < min(FCC, HCP) (references up to the largest count)",
     connections_between),
    ("length_decreases", "17", "The mean connection length decreases for higher numbers of nodes.",
     f"Spearman rho(N, mean length) <= -{TREND_RHO}", length_decreases),
    ("length_after", "17", "The states after compression have marginally greater mean lengths than before.",
     f"median relative change after vs before in (0, {100 * MARGINAL:.0f} %]", length_after_marginally_greater),
    ("length_above_engineered", "17", "The mean length is higher overall than the engineered topologies' "
     "(coinciding with SCP for small counts).", f"above both FCC and HCP at >= {_pct(MAJORITY)} of the counts",
     length_above_engineered),
    ("deviation_spread", "18, 19", "The spectrum of deviation across runs decreases for higher numbers of nodes.",
     "seed spread (max - min) of deviation %, upper half of the counts below the lower half, both states",
     deviation_spread_narrows),
    ("deviation_after", "20", "There was an overall increase in the deviation from the mean length after the "
     "compression process.", "mean deviation % after > before at more than half of the counts", deviation_up_after),
    ("deviation_decreases", "20", "The deviation appears to be decreasing in total when the number of nodes "
     "increases.", f"Spearman rho(N, deviation %) <= -{WEAK_TREND_RHO}", deviation_decreases),
    ("valence_log", "22-24", "The average valence increases at the pace of an approximately logarithmic function of "
     "the number of nodes.", f"fit a + b ln N: b > 0 and R^2 >= {LOG_R2}", valence_logarithmic),
    ("valence_below_8", "24", "For higher numbers of nodes the average valence settles just below 8.",
     f"mean over the counts >= {LARGE_N} in [7, 8)", valence_below_8),
    ("valence_between", "24", "The FCC/HCP average-valence trendlines are above the generated one; SCP's is much "
     "lower.", f"SCP < generated < min(FCC, HCP) at >= {_pct(MAJORITY)} of the counts", valence_between),
    ("valence_converges", "24", "The generated topologies converge closer to FCC/HCP for higher numbers of nodes.",
     "relative |gap| to min(FCC, HCP) average valence: upper half of the counts below the lower half",
     valence_closer_for_large),
    ("eight_cube", "24, I.9", "For 8 nodes the average valence is exactly the SCP's: all runs converged to the "
     "cube.", "every 8-node run: 12 struts, all valence 3, deviation < 1 %", eight_is_cube),
    ("twenty_seven_scp", "24, I.9", "Close to 27 nodes the average valence gets very close to the SCP topology.",
     "average valence at 27 nodes within 10 % of SCP's 4.0", near_27_is_scp),
    ("high_valence_rare", "21, I.8", "The higher valence areas were not as occupied as expected: too few nodes "
     "reach valence 12.", "fewer than 10 % of all nodes (all runs) have valence 10-12", high_valence_rare),
    ("pca_axes", "25", "The first principal component is very close to valence 8 (7 and 9 close as well), the "
     "second almost coincides with valence 5.", "largest |loading|: PC1 on valence 7, 8 or 9; PC2 on 4, 5 or 6 "
     "(PCA of the per-count mean valence fractions)", pca_axes),
    ("strain_increases", "27", "The total amount of strain increases for all topologies as more nodes are used.",
     f"Spearman rho(N, mean |strain|) >= {TREND_RHO} for the generated and each reference", strain_increases),
    ("strain_between", "27", "The generated topologies suffer less strain than FCC but more than HCP and SCP.",
     f"max(HCP, SCP) < generated < FCC at >= {_pct(MAJORITY)} of the counts", strain_between),
    ("strain_per_node", "28", "With strain divided by the number of nodes, the generated topologies perform much "
     "better than all the predefined ones.", f"generated below all three at >= {_pct(MAJORITY)} of the counts",
     strain_per_node_best),
    ("displacement", "29", "The displacement of nodes is much greater in the generated topologies than in the "
     "predefined ones.", f"generated above all three at >= {_pct(MAJORITY)} of the counts", displacement_greater),
    ("centroid_after", "30", "The compression process has a beneficial effect on the centroid displacement.",
     "centroid displacement after < before at more than half of the counts", centroid_better_after),
    ("ratio_1_5", "31", "The compressed/tensioned ratio converges to 1.5 for the generated structures as the "
     "number of nodes increases.", f"mean over the counts >= {LARGE_N} within {100 * RATIO_TOLERANCE:.0f} % of 1.5",
     ratio_to_1_5),
    ("ratio_spread", "31", "The spectrum of the ratio narrows down as the number of nodes increases.",
     "seed std of the ratio: upper half of the counts below the lower half", ratio_spread_narrows),
    ("reference_ratios", "31", "FCC and HCP converge to ratios of 1.75 and 0.95.",
     f"mean over the reference lattices >= {LARGE_N} nodes within {100 * REFERENCE_RATIO_TOLERANCE:.0f} % of each",
     reference_ratios),
    ("ratio_between", "31", "The spectrum of the generated ratio is between the FCC and HCP topologies'.",
     f"between HCP's and FCC's at >= {_pct(MAJORITY)} of the counts", ratio_between),
    ("nodes_most_correlated", "32, I.11", "The number of nodes is the most correlated quantity with all other "
     "measurements (6/8).", "Nodes has the most |r| > 0.7 (ties allowed)", nodes_most_correlated),
    ("ratio_uncorrelated", "32, I.11", "The compressed/tensioned ratio does not correlate well with any other "
     "measurement (0/8).", "no |r| > 0.7 for the ratio", ratio_uncorrelated),
    ("correlation_pattern", "32", "The matrix of pairwise correlations (the thesis's values).",
     f"at least {_pct(CORRELATION_MATCH)} of the 36 pairs on the same side of |r| = 0.7 as the thesis",
     correlation_pattern),
)
"""(key, figure, thesis statement, criterion, check): the checks return (measured text, holds)."""
READS_REFERENCE = ("connections_between", "length_above_engineered", "valence_between", "valence_converges",
                   "strain_between", "strain_per_node", "displacement", "reference_ratios", "ratio_between")
"""The statements whose criterion reads the engineered references (what an ablation of the references reports)."""


def check_statements(ds: Dataset) -> list[Verdict]:
    """Every statement of :data:`STATEMENTS` judged on ``ds``."""
    out = []
    for key, fig, claim, criterion, fn in STATEMENTS:
        try:
            measured, holds = fn(ds)
            verdict = "agrees" if holds else "differs"
        except _Untestable as reason:
            measured, verdict = f"({reason})", "not testable"
        out.append(Verdict(key, fig, claim, measured, verdict, criterion, why(key, verdict)))
    return out
