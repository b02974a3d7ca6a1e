"""Bracing of complete runs: each scene run to its end, the rank of its final lattice before and after bracing,
the struts added, and the braced frame checked again by a dense method (SVD up to 300 nodes, the dense Gram matrix
up to 1,500) in a table and a JSON file.

    python bench/brace_runs.py --scenes all --nodes 0 --seeds 1 --out bench/results/brace_gallery_cpu_2core.json
    python bench/brace_runs.py --scenes cube,torus,dumbbell --nodes 27,64,100,1000 --seeds 1,2,3

``--nodes 0`` takes each scene's own N.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="all")
    ap.add_argument("--nodes", default="0")
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="")
    args = ap.parse_args()

    from warp_lattice.analysis.rigidity import rigidity_analysis
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.scene.registry import builtin_scenes, load_scene

    names = sorted(builtin_scenes()) if args.scenes == "all" else args.scenes.split(",")
    rows = []
    print(f"{'scene':<12} {'N':>5} {'seed':>4} {'conv':>5} {'rank before':>11} {'after':>6} {'3N-6':>6} {'mech':>5} "
          f"{'added':>5} {'lengths (mean)':>15} {'over':>4} {'method':>7} {'dense check':>11} {'brace s':>7} "
          f"{'run s':>6}", flush=True)
    for name in names:
        for n in [int(k) for k in args.nodes.split(",")]:
            for seed in [int(k) for k in args.seeds.split(",")]:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the cavity's two shells are announced
                    scene = load_scene(name)
                    scene = scene.replace(simulation={"seed": seed, **({"nodes": n} if n else {})})
                    t0 = time.perf_counter()
                    result = simulate(scene, args.device, handle_signals=False)
                wall = time.perf_counter() - t0
                b = result.bracing or {}
                frame = result.braced or result.final
                nodes = frame.lattice.n_nodes
                dense = None
                if nodes <= 1500:
                    dense = rigidity_analysis(frame.lattice, method="svd" if nodes <= 300 else "gram")
                rel = b.get("lengths_rel") or []
                row = {"scene": name, "nodes": nodes, "seed": seed, "converged": result.converged,
                       "iterations": result.iterations, "run_s": wall,
                       **{k: b.get(k) for k in ("rank_before", "rank_after", "needed", "mechanisms_before",
                                                "mechanisms_after", "rigid", "added", "lengths_rel", "over_band",
                                                "method", "tolerance", "seconds")},
                       "check_seconds": (b.get("check_before") or {}).get("seconds"),
                       "dense_check": None if dense is None else {"method": dense["method"], "rank": dense["rank"],
                                                                   "mechanisms": dense["mechanisms"]}}
                rows.append(row)
                span = f"{min(rel):.2f}-{max(rel):.2f}" if rel else "-"
                check = "-" if dense is None else f"{dense['mechanisms']} mech"
                print(f"{name:<12} {nodes:>5} {seed:>4} {str(result.converged):>5} {b.get('rank_before', '-'):>11} "
                      f"{b.get('rank_after', '-'):>6} {3 * nodes - 6:>6} {b.get('mechanisms_before', '-'):>5} "
                      f"{b.get('added', 0):>5} {span:>15} {len(b.get('over_band') or []):>4} "
                      f"{b.get('method', '-'):>7} {check:>11} {b.get('seconds', 0.0):>7.2f} {wall:>6.1f}", flush=True)
                if args.out:
                    Path(args.out).write_text(json.dumps({"device": args.device, "runs": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
