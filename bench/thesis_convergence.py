"""Does every run of the thesis's population converge? Runs the cube scene for node counts x seeds.

    python bench/thesis_convergence.py --counts 4:30 --seeds 1:6 --device cpu --jobs 2 --json out.json

Prints one row per run (converged, phase, iterations, wall time, rule counts) and a closing
table of failures; writes all rows as JSON. ``--jobs`` runs worker processes (each compiles
nothing new: the kernel cache is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from warp_lattice.experiment.counts import THESIS_COUNTS  # the 82 counts, documented there


def parse_range(text: str) -> list[int]:
    if text == "thesis":
        return THESIS_COUNTS
    out: list[int] = []
    for part in text.split(","):
        if ":" in part:
            a, b = part.split(":")
            out.extend(range(int(a), int(b)))
        else:
            out.append(int(part))
    return out


def one_run(scene: str, nodes: int, seed: int, device: str) -> dict:
    from warp_lattice import load_scene, simulate

    sc = load_scene(scene).replace(simulation={"nodes": nodes, "seed": seed}, output={"every": 10**9})
    t = time.perf_counter()
    r = simulate(sc, device)
    row = {"scene": scene, "nodes": nodes, "seed": seed, "device": device, "converged": r.converged, "phase": r.phase,
           "iterations": r.iterations, "compressions": r.compressions, "wall_s": time.perf_counter() - t,
           **{f"rule_{k}": v for k, v in r.counters.items()}}
    for name, snap in r.states.items():
        m = snap.measurements()
        row[f"{name}_springs"] = m["springs"]
        row[f"{name}_average_valence"] = m["average_valence"]
        row[f"{name}_deviation_pct"] = m["mean_abs_deviation_pct"]
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cube")
    ap.add_argument("--counts", default="thesis", help="'thesis' (82 counts) or e.g. 4:30,40,64")
    ap.add_argument("--seeds", default="1:6")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    runs = [(n, s) for n in parse_range(args.counts) for s in parse_range(args.seeds)]
    rows = []
    t0 = time.perf_counter()
    if args.jobs > 1:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        _warm_kernel_cache(args.scene, args.device)
        with ProcessPoolExecutor(args.jobs) as pool:
            futs = [pool.submit(one_run, args.scene, n, s, args.device) for n, s in runs]
            for f in as_completed(futs):
                rows.append(f.result())
                _print_row(rows[-1])
    else:
        for n, s in runs:
            rows.append(one_run(args.scene, n, s, args.device))
            _print_row(rows[-1])
    rows.sort(key=lambda r: (r["nodes"], r["seed"]))
    bad = [r for r in rows if not r["converged"]]
    total = time.perf_counter() - t0
    print(f"\n{len(rows)} runs, {len(rows) - len(bad)} converged, {len(bad)} not, wall {total:.0f} s, "
          f"mean iterations {sum(r['iterations'] for r in rows) / max(len(rows), 1):.0f}")
    for r in bad:
        print(f"  NOT CONVERGED nodes {r['nodes']} seed {r['seed']} phase {r['phase']} iterations {r['iterations']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"wall_s": total, "rows": rows}, fh, indent=1)
    return 0 if not bad else 1


def _warm_kernel_cache(scene: str, device: str) -> None:
    """Compile every kernel module once here, so the workers only load them from the cache."""
    from warp_lattice import load_scene, simulate

    simulate(load_scene(scene).replace(simulation={"nodes": 8, "max_iterations": 5}), device)


def _print_row(r: dict) -> None:
    print(f"{r['nodes']:>4} seed {r['seed']}  {'ok ' if r['converged'] else 'NO '} {r['phase']:<9} "
          f"it {r['iterations']:>7}  {r['wall_s']:6.1f} s  kicks {r['rule_jam_kicks']:>3}  "
          f"breaker {r['rule_breaker']:>5}  avg val {r.get('after_compression_average_valence', float('nan')):.2f}",
          flush=True)


if __name__ == "__main__":
    sys.exit(main())
