"""Quality of two experiment populations side by side (a reference pace against another).

    python bench/pace_quality.py THESIS_DIR OTHER_DIR --json pace_quality.json

Each DIR is an experiment store (``warp-lattice experiment --out DIR``, its ``runs/*.json``). Per state (before and
after compression) and measure, for every node count present in both: the reference's seed mean and seed spread
(max - min over its seeds), and the other's seed mean. A measure "matches" at a count where the other's mean lies
within the reference's seed range widened by half its spread on each side (the range two more seeds of the
reference would be expected to reach); the table gives the share of counts that match, the mean difference and
the mean reference spread. Also the iterations of the runs and the fill of the states.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

MEASURES = ("mean_abs_deviation_pct", "average_valence", "laman_excess", "mean_length", "coverage", "void",
            "top_gap", "valence_3_4", "valence_5_8", "valence_9_12")
STATES = ("before_compression", "after_compression")


def _values(state: dict) -> dict[str, float]:
    out = {k: float(state[k]) for k in ("mean_abs_deviation_pct", "average_valence", "laman_excess", "mean_length")}
    f = state.get("fill") or {}
    for k in ("coverage", "void", "top_gap"):
        out[k] = float(f[k]) if f.get("available") else float("nan")
    hist = np.asarray(state["valence_histogram"], dtype=float)
    hist = np.pad(hist, (0, max(0, 13 - len(hist))))
    total = hist.sum() or 1.0
    out["valence_3_4"] = hist[3:5].sum() / total
    out["valence_5_8"] = hist[5:9].sum() / total
    out["valence_9_12"] = hist[9:13].sum() / total
    return out


def load(folder: Path) -> tuple[dict, list[dict]]:
    """{(state, nodes): {measure: [value per seed]}} and the run rows (nodes, seed, iterations, converged)."""
    by = defaultdict(lambda: defaultdict(list))
    runs = []
    for path in sorted((folder / "runs").glob("*.json")):
        r = json.loads(path.read_text())
        runs.append({"nodes": r["nodes"], "seed": r["seed"], "iterations": r["iterations"],
                     "converged": r["converged"], "wall_time_s": r.get("wall_time_s")})
        for state in STATES:
            if state in r.get("states", {}):
                for k, v in _values(r["states"][state]).items():
                    by[(state, r["nodes"])][k].append(v)
    return by, runs


def compare(ref: dict, other: dict) -> list[dict]:
    rows = []
    for state in STATES:
        counts = sorted(n for s, n in ref if s == state and (s, n) in other)
        for m in MEASURES:
            match, diffs, spreads = 0, [], []
            for n in counts:
                a, b = np.asarray(ref[(state, n)][m]), np.asarray(other[(state, n)][m])
                if np.isnan(a).all() or np.isnan(b).all():
                    continue
                lo, hi = np.nanmin(a), np.nanmax(a)
                spread = hi - lo
                mean_b = np.nanmean(b)
                match += bool(lo - spread / 2 - 1e-12 <= mean_b <= hi + spread / 2 + 1e-12)
                diffs.append(mean_b - np.nanmean(a))
                spreads.append(spread)
            k = len(diffs)
            rows.append({"state": state, "measure": m, "counts": k, "match_share": match / k if k else None,
                         "mean_difference": float(np.mean(diffs)) if k else None,
                         "mean_reference_spread": float(np.mean(spreads)) if k else None})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", type=Path)
    ap.add_argument("other", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    ref, ref_runs = load(args.reference)
    other, other_runs = load(args.other)
    rows = compare(ref, other)
    print(f"{'state':<19} {'measure':<24} {'counts':>6} {'match':>6} {'mean diff':>10} {'ref spread':>10}")
    for r in rows:
        if r["counts"]:
            print(f"{r['state']:<19} {r['measure']:<24} {r['counts']:>6} {r['match_share']:6.0%} "
                  f"{r['mean_difference']:10.4g} {r['mean_reference_spread']:10.4g}")
    summary = {}
    for name, runs in (("reference", ref_runs), ("other", other_runs)):
        it = np.array([r["iterations"] for r in runs])
        summary[name] = {"folder": str(getattr(args, name)), "runs": len(runs),
                         "converged": sum(r["converged"] for r in runs), "iterations_mean": float(it.mean()),
                         "iterations_median": float(np.median(it)), "iterations_max": int(it.max()),
                         "iterations_sum": int(it.sum())}
        print(f"{name:<9} {len(runs)} runs, {summary[name]['converged']} converged; iterations mean "
              f"{it.mean():,.0f}, median {np.median(it):,.0f}, max {it.max():,}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "runs": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
