"""Time one full iteration at fixed l0 (the controller's inner loop), per size and scene.

    python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --json step.json

One iteration = temporary positions, hash-grid spring rebuild into the edge buffer, atomic
force accumulation, mesh boundary response with the pad, move and damping, and the
reductions the controller reads (one small device-to-host copy). l0 is set to the spacing a
converged lattice has (so springs per node are realistic) after a short settling run.
Reports the median of many iterations after warm-up, timed with device synchronisation.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np


def bench_one(scene_name: str, n: int, device: str, iterations: int, warmup: int) -> dict:
    import warp as wp

    from warp_lattice.iteration import StepConstants, Stepper, sample_inside
    from warp_lattice.scale import run_scale
    from warp_lattice.scene import load_scene
    from warp_lattice.state import LatticeState

    dev = wp.get_device(device)
    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    t0 = time.perf_counter()
    pos = sample_inside(env, n, np.random.default_rng(1), dev)
    t_sample = time.perf_counter() - t0
    mem0 = wp.get_mempool_used_mem_current(dev) if dev.is_cuda else 0
    state = LatticeState(pos, dev, edge_capacity=int(sim.edge_capacity_per_node * n))
    st = Stepper(state, env, StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence,
                                           sim.winding_accuracy, sc.spacing))
    top = float(env.bounds[1, 2])
    # at l0 = 1.1 s (s = L / N^(1/3)) random points have about the valence of a settled lattice (~9)
    l0 = 1.1 * sc.spacing
    mean_val = 8.0
    for _ in range(warmup):
        s = st.step(l0, top, mean_val)
        mean_val = 2.0 * s.springs / n
    wp.synchronize_device(dev)
    times = []
    for _ in range(iterations):
        t = time.perf_counter()
        s = st.step(l0, top, mean_val)
        wp.synchronize_device(dev)
        times.append(time.perf_counter() - t)
        mean_val = 2.0 * s.springs / n
    mem = (wp.get_mempool_used_mem_current(dev) - mem0) if dev.is_cuda else _host_bytes(state)
    ms = 1e3 * statistics.median(times)
    return {"scene": scene_name, "device": device, "device_name": dev.name, "nodes": n, "ms_per_iteration": ms,
            "ms_p10": 1e3 * float(np.percentile(times, 10)), "ms_p90": 1e3 * float(np.percentile(times, 90)),
            "node_iterations_per_s": n / (ms * 1e-3), "springs": s.springs, "average_valence": 2 * s.springs / n,
            "edge_capacity": state.edge_capacity, "edge_occupancy": s.springs / state.edge_capacity,
            "bytes_per_node": mem / n, "sample_s": t_sample, "iterations_timed": iterations}


def _host_bytes(state) -> int:
    return sum(a.capacity for a in (state.x, state.v, state.t, state.f, state.valence, state.clearance, state.edges))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--scenes", default="cube,torus")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    rows = []
    for scene in args.scenes.split(","):
        for n in (int(float(x)) for x in args.sizes.split(",")):
            rows.append(bench_one(scene, n, args.device, args.iterations, args.warmup))
            r = rows[-1]
            print(f"{r['scene']:<8} {r['device_name']:<22} N {n:>10}  {r['ms_per_iteration']:9.3f} ms/it  "
                  f"{r['node_iterations_per_s']:9.3g} node-it/s  val {r['average_valence']:5.2f}  "
                  f"occ {r['edge_occupancy']:.2f}  {r['bytes_per_node']:6.0f} B/node", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
