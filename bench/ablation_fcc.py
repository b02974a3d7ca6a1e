"""Ablation: FCC's orientation in the cube (issue: every difference from the thesis explained).

    python bench/ablation_fcc.py --store results --json fcc.json     # results: an experiment's --out (kept)

The thesis's references are FCC, HCP and SCP lattices in the cube; it does not say how FCC is oriented. The
experiment builds FCC in close-packed layers parallel to the floor (the orientation that gives the thesis's 231
spheres in the 6 d cube). This rebuilds the references with each FCC orientation of
``warp_lattice.analysis.references.FCC_LAYERINGS`` (HCP and SCP unchanged), judges the statements again on the same
generated lattices (the store's runs), and prints, per orientation, FCC's mean compressed/tensioned ratio and
mean |strain| over its lattices of 100 nodes or more, and the verdict of every statement that reads a reference.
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
    import numpy as np
    import warp as wp

    wp.config.quiet = True
    from warp_lattice.analysis.references import FCC_LAYERINGS
    from warp_lattice.errors import OutputError
    from warp_lattice.experiment.engineered import reference_rows
    from warp_lattice.experiment.outputs import reference_population
    from warp_lattice.experiment.statements import READS_REFERENCE, check_statements

    try:
        pop = reference_population(args.store)
    except OutputError as exc:
        print(exc, file=sys.stderr)
        return 2
    records = pop.records
    out = {"store": str(args.store), "runs": len(records), "layerings": {}}
    for layering in FCC_LAYERINGS:
        t = time.perf_counter()
        refs = reference_rows(pop.side, pop.counts, device=args.device, fcc_layering=layering)
        ds = pop.dataset(refs)
        verdicts = {v.key: v for v in check_statements(ds)}
        fcc = [r for r in refs if r["kind"] == "fcc" and r["nodes"] >= 100]
        ratio = float(np.nanmean([r["compression_tension_ratio"] for r in fcc if r.get("compression_tension_ratio")
                                  is not None]))
        strain = float(np.nanmean([r["strain_pct"] for r in fcc]))
        out["layerings"][layering] = {
            "fcc_lattices": len([r for r in refs if r["kind"] == "fcc"]), "fcc_ratio_100": ratio,
            "fcc_strain_pct_100": strain, "seconds": time.perf_counter() - t,
            "verdicts": {k: {"verdict": verdicts[k].verdict, "measured": verdicts[k].measured}
                         for k in READS_REFERENCE}}
        print(f"\nFCC {layering}: {out['layerings'][layering]['fcc_lattices']} lattices; >= 100 nodes: "
              f"compressed/tensioned {ratio:.2f} (thesis 1.75), mean |strain| {strain:.4f} %", flush=True)
        for k in READS_REFERENCE:
            print(f"  {k:<24} {verdicts[k].verdict:<12} {verdicts[k].measured}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
