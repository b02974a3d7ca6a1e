"""Ablation: the valence PCA (statement 17) by the rows' normalisation and by the node counts it spans.

    python bench/ablation_pca.py --means docs/experiment/means.csv --json pca.json

The thesis (figure 25) runs "a principal component analysis ... according to valence distribution" over the
members of its population and finds the first component "very close to the valence of 8 with valences of 7 and
9 being very close as well", the second "almost coincides with the valence of 5". It says neither whether a
member's distribution is its node counts per valence or their fractions, nor (the counts being a reconstruction)
which node counts it spans. This runs the PCA of the per-count mean histograms after compression (an
experiment's ``means.csv``) both ways, over the counts from 4, 30 and 100 up, and prints each component's three
largest loadings.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--means", default="docs/experiment/means.csv")
    ap.add_argument("--state", default="after_compression")
    ap.add_argument("--from-counts", default="4,30,100", help="smallest node count of each PCA")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    import numpy as np

    from warp_lattice.analysis.population import valence_pca

    rows = [r for r in csv.DictReader(open(args.means)) if r["state"] == args.state]
    cols = sorted((c for c in rows[0] if c.startswith("valence_") and c[8:].isdigit()), key=lambda c: int(c[8:]))
    out = []
    print(f"{'rows':<10} {'counts':>8} {'members':>8}  PC1 (share): top loadings           PC2 (share): top loadings")
    for normalise in (True, False):
        for lo in (int(x) for x in args.from_counts.split(",")):
            sub = [r for r in rows if int(r["nodes"]) >= lo]
            h = np.array([[float(r[c] or 0.0) for c in cols] for r in sub])
            p = valence_pca(h, normalise=normalise)
            comps, share = p["components"], p["explained_variance_ratio"]
            tops = [[(int(v), float(c[v])) for v in np.argsort(-np.abs(c))[:3]] for c in comps[:2]]
            row = {"rows": "fractions" if normalise else "node counts", "from_nodes": lo, "members": len(sub),
                   "pc1": tops[0], "pc1_share": float(share[0]), "pc2": tops[1], "pc2_share": float(share[1]),
                   "thesis_pc1": tops[0][0][0] in (7, 8, 9), "thesis_pc2": tops[1][0][0] in (4, 5, 6)}
            holds = row["thesis_pc1"] and row["thesis_pc2"]
            row["verdicts"] = {"pca_axes": {"verdict": "agrees" if holds else "differs",
                                            "measured": f"PC1 largest on valence {tops[0][0][0]}, "
                                                        f"PC2 on {tops[1][0][0]}"}}
            out.append(row)

            def text(t):
                return ", ".join(f"{v}: {x:+.2f}" for v, x in t)

            print(f"{row['rows']:<11} {'>= ' + str(lo):>7} {len(sub):>8}  ({share[0]:.2f}) {text(tops[0]):<26} "
                  f"({share[1]:.2f}) {text(tops[1])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"means": str(args.means), "state": args.state, "rows": out}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
