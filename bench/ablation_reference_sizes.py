"""Ablation: which engineered lattices the generated ones are compared with (the reference-size rule).

    python bench/ablation_reference_sizes.py --store results --json sizes.json   # results: an experiment's --out

The thesis compares its lattices with FCC, HCP and SCP "in the same cube" and names some of their node counts
(FCC 45, 96, 200; HCP 48, 100, 180; SCP 8 ... 216) without saying how they were sized. The experiment builds, per
kind, the whole lattices (a whole number of nodes along the edge) and, for every node count N of the population,
the largest lattice of at most N nodes (``warp_lattice.experiment.engineered.SIZES``: "counts"). This judges the
statements again on the same generated lattices (the store's runs) against the whole lattices only ("whole"), and
prints, per rule, how many lattices of each kind there are and the verdict of every statement that reads a
reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="an experiment's --out folder, with its runs/ kept")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    import warp as wp

    wp.config.quiet = True
    from warp_lattice.errors import OutputError
    from warp_lattice.experiment.engineered import KINDS, SIZES, reference_rows
    from warp_lattice.experiment.outputs import reference_population
    from warp_lattice.experiment.statements import READS_REFERENCE, check_statements

    try:
        pop = reference_population(args.store)
    except OutputError as exc:
        print(exc, file=sys.stderr)
        return 2
    out = {"store": str(args.store), "runs": len(pop.records), "sizes": {}}
    for sizes in SIZES:
        t = time.perf_counter()
        refs = reference_rows(pop.side, pop.counts, device=args.device, sizes=sizes)
        verdicts = {v.key: v for v in check_statements(pop.dataset(refs))}
        lattices = {k: sorted(r["nodes"] for r in refs if r["kind"] == k) for k in KINDS}
        out["sizes"][sizes] = {
            "lattices": lattices, "seconds": time.perf_counter() - t,
            "verdicts": {k: {"verdict": v.verdict, "measured": v.measured} for k, v in verdicts.items()}}
        print(f"\nreferences {sizes}: " + ", ".join(f"{k.upper()} {len(n)}" for k, n in lattices.items()), flush=True)
        for k in READS_REFERENCE:
            print(f"  {k:<24} {verdicts[k].verdict:<12} {verdicts[k].measured}")
    a, b = (out["sizes"][s]["verdicts"] for s in SIZES)
    moved = [k for k in a if a[k]["verdict"] != b[k]["verdict"]]
    print(f"\nverdicts that move: {', '.join(moved) if moved else 'none'}")
    out["moved"] = moved
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
