"""Where the GPU time of one iteration goes: every kernel, copy and memset, per iteration (CUDA only).

    python bench/kernel_times.py --sizes 100000,10000000 --json kernel_times.json

The stepper of one lattice (gather pass over the Verlet list, slots reordered at each list build) in the
1000-cube, settled for ``--settle`` iterations at l0 = 1.1 L / N^(1/3) as ``bench/step.py`` does, then
``--iterations`` iterations recorded with Warp's activity timing (``wp.timing_begin``). Rows: the
activity, how many times it ran, microseconds per iteration, share of the iteration.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def profile(n: int, settle: int, iterations: int, queue: bool = False) -> list[dict]:
    import warp as wp

    from warp_lattice.engine.iteration import StepConstants, sample_inside
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper
    from warp_lattice.scene.registry import load_scene
    from warp_lattice.scene.scale import run_scale

    scene = load_scene("cube").replace(simulation={"nodes": n, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    dev = wp.get_device("cuda")
    state = LatticeState(sample_inside(env, n, np.random.default_rng(1), dev), dev, int(sim.edge_capacity_per_node * n))
    st = Stepper.one(state, env, StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence,
                                               sim.winding_accuracy, sc.spacing), reorder_every=1,
                     boundary_queue=queue, graph=False)  # kernel by kernel: each launch is its own activity
    l0, top, mv = 1.1 * sc.spacing, float(env.bounds[1, 2]), 0.0
    for _ in range(settle):
        mv = 2.0 * st.step_one(l0, top, mv).springs / n
    wp.synchronize_device(dev)
    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
    for _ in range(iterations):
        mv = 2.0 * st.step_one(l0, top, mv).springs / n
    results = wp.timing_end()
    agg: dict[str, list] = {}
    for r in results:
        name = r.name.split("(")[0].removeprefix("forward kernel ").rsplit("_", 1)[0] if "kernel" in r.name \
            else r.name
        entry = agg.setdefault(name, [0, 0.0])
        entry[0] += 1
        entry[1] += r.elapsed
    total = sum(t for _, t in agg.values())
    return [{"device_name": dev.name, "nodes": n, "boundary_queue": queue, "activity": name, "calls": c,
             "us_per_iteration": t / iterations * 1e3, "share": t / total}
            for name, (c, t) in sorted(agg.items(), key=lambda kv: -kv[1][1])]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100000,10000000")
    ap.add_argument("--settle", type=int, default=500)
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--queue", action="store_true", help="also profile the queued boundary response (two passes)")
    args = ap.parse_args()
    import warp as wp

    if wp.get_cuda_device_count() == 0:
        print("kernel_times.py: needs a CUDA device (Warp's activity timing is CUDA only)", file=sys.stderr)
        return 2
    rows = []
    runs = [(int(float(s)), q) for s in args.sizes.split(",") for q in ((False, True) if args.queue else (False,))]
    for n, queue in runs:
        part = profile(n, args.settle, args.iterations, queue)
        rows += part
        label = "queued boundary" if queue else ""
        print(f"{'N':>10} {'activity':<40} {'calls':>6} {'us/it':>9} {'share':>6}  ({part[0]['device_name']}) {label}")
        for r in part:
            print(f"{n:>10} {r['activity']:<40} {r['calls']:>6} {r['us_per_iteration']:9.1f} {r['share']:6.1%}")
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
