"""Complete runs over the shape gallery, many seeds and sizes: which ones fail to converge, fill, or stay calm.

    python bench/robustness.py --scenes all --nodes 60,150 --seeds 1:5 --workers 2 --json out.json
    python bench/robustness.py --set simulation.min_mean_valence=3 ...     # a parameter changed for every run

Each row: scene, N, seed, converged, the phase it ended in, iterations, whether the final lattice fills the envelope,
a fault if one stopped the run, and the largest node speed in the log over l0 (a lattice that "boils" moves its
nodes by a good part of l0 an iteration). The summary counts the runs that did not converge or fill.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor


def one(job: tuple[str, int, int, dict, int]) -> dict:
    scene_name, n, seed, changes, limit = job
    import warp as wp

    wp.config.quiet = True
    from warp_lattice import load_scene, simulate
    from warp_lattice.errors import LatticeError

    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": seed, **({"max_iterations": limit}
                                                                                   if limit else {})})
    for section, values in changes.items():
        scene = scene.replace(**{section: values})
    t = time.perf_counter()
    row = {"scene": scene_name, "nodes": n, "seed": seed}
    try:
        r = simulate(scene, "cpu")
    except LatticeError as exc:
        r = getattr(exc, "result", None)
        row["fault"] = str(exc).splitlines()[0]
        if r is None:
            return {**row, "converged": False, "wall_s": time.perf_counter() - t}
    speeds = [row_["max_speed"] / max(row_["l0"], 1e-30) for row_ in r.log if row_.get("l0")]
    row.update(converged=bool(r.converged), phase=r.phase, iterations=r.iterations, unfilled=list(r.unfilled),
               fault=row.get("fault") or (r.fault or {}).get("message"), peak_speed_over_l0=max(speeds, default=0.0),
               jam_kicks=r.counters.get("jam_kicks"), wall_s=time.perf_counter() - t)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="all")
    ap.add_argument("--nodes", default="60,150")
    ap.add_argument("--seeds", default="1:5", help="a:b (inclusive) or a list")
    ap.add_argument("--set", action="append", default=[], help="section.key=value, for every run (repeatable)")
    ap.add_argument("--max-iterations", type=int, default=0, help="0: the scene's guard")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from warp_lattice.scene.registry import builtin_scenes

    scenes = sorted(builtin_scenes()) if args.scenes == "all" else args.scenes.split(",")
    if ":" in args.seeds:
        a, b = (int(k) for k in args.seeds.split(":"))
        seeds = list(range(a, b + 1))
    else:
        seeds = [int(k) for k in args.seeds.split(",")]
    from warp_lattice.scene.toml_input import parse_assignments

    changes = parse_assignments(args.set)
    jobs = [(s, int(n), seed, changes, args.max_iterations) for s in scenes for n in args.nodes.split(",")
            for seed in seeds]
    print(f"{len(jobs)} runs, {args.workers} workers, changes {changes or 'none'}", flush=True)
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(one, jobs):
            rows.append(row)
            bad = "" if row["converged"] and not row.get("unfilled") else "  <-- " + (
                row.get("fault") or f"phase {row.get('phase')}" + (f", unfilled {row['unfilled']}"
                                                                   if row.get("unfilled") else ""))
            print(f"{row['scene']:<12} {row['nodes']:>6} {row['seed']:>3} {str(row['converged']):>5} "
                  f"{row.get('iterations', 0):>8} {row.get('peak_speed_over_l0', 0):8.3f} {row['wall_s']:7.1f} s{bad}",
                  flush=True)
    failed = [r for r in rows if not r["converged"] or r.get("unfilled")]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} converged and fill; {len(failed)} did not "
          f"({time.perf_counter() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"changes": changes, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
