"""Failure mode 10 (``fill.keep_before``) on the runs that found it: the cube, 14 nodes, c_D = 1.05, seeds 1-5.

Runs each twice, with the rule and without it, prints a table (the states' l0 and interior void, the final lattice's
void, converged), writes it as JSON, and draws the lattice before and after the compressions of each seed::

    python bench/keep_before.py --out keep_before.json --figure keep_before.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from warp_lattice.engine.simulate import simulate
from warp_lattice.figures import gallery_grid
from warp_lattice.scene.registry import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=14)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--c-D", type=float, default=1.05, dest="c_D")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="keep_before.json")
    ap.add_argument("--figure", default="")
    args = ap.parse_args()
    rows, items = [], []
    print(f"{'seed':>4} {'l0 before':>9} {'void':>6} {'l0 after':>8} {'void':>6} {'kept':>19} {'final void':>10} "
          f"{'converged':>9} {'without':>9}")
    for seed in range(1, args.seeds + 1):
        scene = load_scene("cube").replace(simulation={"nodes": args.nodes, "seed": seed, "c_D": args.c_D})
        r = simulate(scene, args.device)
        off = simulate(scene.replace(fill={"keep_before": False}), args.device)
        b, a = r.states["before_compression"], r.states["after_compression"]
        row = {"seed": seed, "l0_before": b.l0, "void_before": r.fill["before_compression"]["void"],
               "l0_after": a.l0, "void_after": r.fill["after_compression"]["void"], "kept": r.kept,
               "final_void": r.fill["final"]["void"], "converged": r.converged, "iterations": r.iterations,
               "converged_without": off.converged, "unfilled_without": off.unfilled}
        rows.append(row)
        print(f"{seed:>4} {b.l0:>9.1f} {row['void_before']:>6.3f} {a.l0:>8.1f} {row['void_after']:>6.3f} "
              f"{(r.kept or {}).get('state', '-'):>19} {row['final_void']:>10.3f} {str(r.converged):>9} "
              f"{str(off.converged):>9}")
        items += [(f"seed {seed}: before, void {row['void_before']:.2f} s", b.lattice),
                  (f"seed {seed}: after, void {row['void_after']:.3f} s", a.lattice)]
    Path(args.out).write_text(json.dumps({"scene": "cube", "nodes": args.nodes, "c_D": args.c_D,
                                          "device": args.device, "runs": rows}, indent=1))
    if args.figure:
        gallery_grid(items, Path(args.figure), columns=4,
                     title=f"cube, {args.nodes} nodes, c_D = {args.c_D}: before and after the compressions")
    print(f"wrote {args.out}" + (f" and {args.figure}" if args.figure else ""))


if __name__ == "__main__":
    main()
