"""Ablation: the structural test's gravity step and its iterations (the thesis gives "a small amount of gravity",
no number, and 1000 iterations).

    python bench/ablation_gravity.py --store results --ratios 1e-5,1e-4,1e-3 --json gravity.json
    python bench/ablation_gravity.py --store results --ratios 1e-4 --iterations 300,1000,3000 --json iterations.json

The test (Appendix I.10: k = 1/12, no envelope, a floor at the lowest node, 1000 iterations) moves every node by
a gravity step an iteration; the experiment takes 1e-4 of the mean strut length. This repeats the test on the
store's lattices (both states of every run; an experiment's --out folder with its runs kept) and on the
engineered references at each ratio, judges the statements again, and prints per ratio the generated and FCC
mean |strain| and compressed/tensioned ratio over the counts >= 100 and the verdict of every statement that
reads the structural test. The store's own ratio and iterations reproduce its report (a check of this script).
Each combination of ``--ratios`` and ``--iterations`` is one row (keyed ``"RATIO"`` at 1000 iterations, as before,
and ``"RATIO@ITERATIONS"`` otherwise).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

STRUCTURAL = ("strain_increases", "strain_between", "strain_per_node", "displacement", "centroid_after",
              "ratio_1_5", "ratio_spread", "reference_ratios", "ratio_between", "nodes_most_correlated",
              "ratio_uncorrelated", "correlation_pattern")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="an experiment's --out folder, with its runs/ kept")
    ap.add_argument("--ratios", default="1e-5,1e-4,1e-3", help="gravity steps over the mean strut length")
    ap.add_argument("--iterations", default="1000", help="the test's iterations (comma-separated)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    import numpy as np
    import warp as wp

    wp.config.quiet = True
    from warp_lattice.analysis.structure import default_gravity, dynamic_gravity_test
    from warp_lattice.analysis.summary import jsonable
    from warp_lattice.errors import OutputError
    from warp_lattice.experiment.engineered import reference_rows
    from warp_lattice.experiment.outputs import reference_population
    from warp_lattice.experiment.record import STATES, lattice_from_record
    from warp_lattice.experiment.statements import LARGE_N, check_statements

    try:
        pop = reference_population(args.store)
    except OutputError as exc:
        print(exc, file=sys.stderr)
        return 2
    records = pop.records
    lattices = {(i, s): lattice_from_record(r["states"][s]) for i, r in enumerate(records) for s in STATES
                if (r.get("states") or {}).get(s, {}).get("lattice")}
    out = {"store": str(args.store), "runs": len(records), "ratios": {}}
    combos = [(float(r), int(n)) for r in args.ratios.split(",") for n in args.iterations.split(",")]
    for ratio, iterations in combos:
        t = time.perf_counter()
        for (i, s), lat in lattices.items():
            analysis = records[i]["states"][s].setdefault("analysis", {})
            analysis["structure_dynamic"] = jsonable(dynamic_gravity_test(
                lat, device=args.device, gravity=default_gravity(lat, ratio), iterations=iterations))
        refs = reference_rows(pop.side, pop.counts, device=args.device, gravity_ratio=ratio,
                              structure_iterations=iterations)
        ds = pop.dataset(refs)
        verdicts = {v.key: v for v in check_statements(ds)}
        big = [m for m in ds.means if m["state"] == "after_compression" and m["nodes"] >= LARGE_N]
        fcc = [r for r in refs if r["kind"] == "fcc" and r["nodes"] >= LARGE_N]

        def mean(rows, key):
            return float(np.nanmean([np.nan if r.get(key) is None else r[key] for r in rows]))

        row = {"iterations": iterations, "generated_strain_pct": mean(big, "strain_pct"),
               "fcc_strain_pct": mean(fcc, "strain_pct"),
               "generated_ratio": mean(big, "compression_tension_ratio"),
               "fcc_ratio": mean(fcc, "compression_tension_ratio"), "seconds": time.perf_counter() - t,
               "verdicts": {k: {"verdict": verdicts[k].verdict, "measured": verdicts[k].measured} for k in STRUCTURAL}}
        out["ratios"][f"{ratio:g}" if iterations == 1000 else f"{ratio:g}@{iterations}"] = row
        print(f"\ngravity {ratio:g} of the mean strut length, {iterations} iterations ({row['seconds']:.0f} s): "
              f"counts >= {LARGE_N}: mean "
              f"|strain| generated {row['generated_strain_pct']:.4f} %, FCC {row['fcc_strain_pct']:.4f} %; "
              f"compressed/tensioned generated {row['generated_ratio']:.2f}, FCC {row['fcc_ratio']:.2f}", flush=True)
        for k in STRUCTURAL:
            print(f"  {k:<24} {verdicts[k].verdict:<12} {verdicts[k].measured}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
