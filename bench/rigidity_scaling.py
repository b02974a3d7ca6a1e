"""The rank check at scale: mechanisms of perturbed FCC lattices with planted ones, found by LOBPCG, timed.

Each lattice is the FCC reference of about N nodes in the 1000-cube, every node moved by 5 % of the spacing (generic
positions), with ``--plant`` interior nodes, no two neighbours, stripped to two struts (one mechanism each). The check
must find exactly the planted mechanisms; ``--brace`` also braces the lattice (which checks it twice).

    python bench/rigidity_scaling.py --sizes 10000,100000 --plant 3 --out bench/results/rigidity_scaling_cpu_2core.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np


def planted(n: int, plant: int, seed: int = 1):
    """(lattice, planted nodes): perturbed FCC of about ``n`` nodes, ``plant`` nodes left with two struts."""
    from warp_lattice.analysis.references import perturbed, reference_lattice, with_planted_mechanisms

    lat = perturbed(reference_lattice("fcc", 1000.0, target_nodes=n, envelope=False), 0.05, seed)
    return with_planted_mechanisms(lat, plant, seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--plant", type=int, default=3)
    ap.add_argument("--brace", default="", help="sizes to brace as well (comma-separated)")
    ap.add_argument("--machine", default="2-core CPU")
    ap.add_argument("--out", default="")
    args = ap.parse_args()

    from warp_lattice.analysis.bracing import brace
    from warp_lattice.analysis.mechanisms import find_mechanisms

    rows = []
    print(f"{'N':>8} {'struts':>8} {'planted':>7} {'found':>5} {'exact':>5} {'iters':>5} {'next/lmax':>9} "
          f"{'check s':>8} {'brace s':>8} {'added':>5} {'after':>5} {'load':>5}", flush=True)
    for n in [int(k) for k in args.sizes.split(",")]:
        lat, nodes = planted(n, args.plant)
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        m = find_mechanisms(lat, method="lobpcg")
        check = time.perf_counter() - t0
        row = {"nodes": lat.n_nodes, "struts": lat.n_edges, "planted": len(nodes), "found": m.count,
               "exact": m.exact, "iterations": m.iterations, "next_value": m.next_value, "tolerance": m.tolerance,
               "check_s": check, "load_average_before": load}
        if str(n) in args.brace.split(","):
            t0 = time.perf_counter()
            b = brace(lat, method="lobpcg")
            row.update(brace_s=time.perf_counter() - t0, added=len(b.added), mechanisms_after=b.after["mechanisms"],
                       lengths_rel=(b.lengths / lat.lengths().mean()).tolist())
        rows.append(row)
        print(f"{row['nodes']:>8} {row['struts']:>8} {row['planted']:>7} {row['found']:>5} {str(row['exact']):>5} "
              f"{row['iterations']:>5} {row['next_value']:>9.2e} {check:>8.1f} {row.get('brace_s', np.nan):>8.1f} "
              f"{row.get('added', '-'):>5} {row.get('mechanisms_after', '-'):>5} {load:>5.1f}", flush=True)
        if args.out:
            Path(args.out).write_text(json.dumps({
                "machine": args.machine, "cpus": os.cpu_count(), "host": platform.node(),
                "threads": os.environ.get("OPENBLAS_NUM_THREADS"), "runs": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
