"""Time one full iteration (the controller's inner loop) per size, scene and variant.

    python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --json step.json

One iteration = temporary positions, the Verlet candidate list (rebuilt when the moves could have used its skin
up), the strut test where the envelope is concave, the gather pass (springs and forces per node, fixed point), the
boundary response with the pad, move and damping, and the reductions the controller reads (small device-to-host
copies and one synchronisation). Nodes start uniform in the envelope and are settled for ``--settle`` iterations
at l0 = 1.1 L / N^(1/3) (random points then have about the valence of a settled lattice, ~9), so the timed
iterations are ones a run really does (a list rebuilt now and then, counted). Median of ``--iterations``
iterations, each timed with device synchronisation (``node-it/s`` is of the median; the mean column includes the
iterations that rebuilt the list, counted under ``builds``; the JSON's ``ms_list_build_mean`` is the mean of those
alone).

Variants of the one stepper (a batch of one world): ``graphs`` (the default of a run: the iteration replayed from
two captured graphs), ``launches`` (kernel by kernel), ``queued`` (graphs, the boundary response in two passes:
the nodes that need a mesh query gathered into a queue first; the same iteration bit for bit), ``skin0`` (the list
rebuilt every iteration, kernel by kernel).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

VARIANTS = {"graphs": {"graph": True, "boundary_queue": False}, "launches": {"graph": False, "boundary_queue": False},
            "queued": {"graph": True, "boundary_queue": True},
            "skin0": {"graph": False, "boundary_queue": False, "verlet_skin": 0.0}}


def bench_one(scene_name: str, n: int, device: str, variant: str, iterations: int, settle: int) -> dict:
    import warp as wp

    from warp_lattice.engine.iteration import StepConstants, sample_inside
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper
    from warp_lattice.scene.registry import load_scene
    from warp_lattice.scene.scale import run_scale

    dev = wp.get_device(device)
    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    t0 = time.perf_counter()
    pos = sample_inside(env, n, np.random.default_rng(1), dev)
    t_sample = time.perf_counter() - t0
    wp.synchronize_device(dev)
    mem0 = wp.get_mempool_used_mem_current(dev) if dev.is_cuda else 0
    consts = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                           sc.spacing)
    top = float(env.bounds[1, 2])
    l0 = 1.1 * sc.spacing
    options = {"verlet_skin": sim.verlet_skin, **VARIANTS[variant]}
    state = LatticeState(pos, dev, edge_capacity=int(sim.edge_capacity_per_node * n))
    ws = Stepper.one(state, env, consts, reorder_every=1, **options)

    def step(mv: float):
        return ws.step_one(l0, top, mv).springs
    mean_val = 0.0
    for _ in range(settle):
        mean_val = 2.0 * step(mean_val) / n
    wp.synchronize_device(dev)
    builds0 = ws.list_builds
    times, rebuilt = [], []
    for _ in range(iterations):
        before = ws.list_builds
        t = time.perf_counter()
        springs = step(mean_val)
        wp.synchronize_device(dev)
        times.append(time.perf_counter() - t)
        rebuilt.append(ws.list_builds > before)
        mean_val = 2.0 * springs / n
    with_build = [dt for dt, r in zip(times, rebuilt, strict=True) if r]
    mem = (wp.get_mempool_used_mem_current(dev) - mem0) if dev.is_cuda else _state_bytes(state)
    ms = 1e3 * statistics.median(times)
    return {"scene": scene_name, "variant": variant, "device": device, "device_name": dev.name, "nodes": n,
            "ms_per_iteration": ms, "ms_mean": 1e3 * float(np.mean(times)),
            "ms_p10": 1e3 * float(np.percentile(times, 10)), "ms_p90": 1e3 * float(np.percentile(times, 90)),
            "ms_list_build_mean": 1e3 * float(np.mean(with_build)) if with_build else None,
            "node_iterations_per_s": n / (ms * 1e-3), "springs": springs, "average_valence": 2 * springs / n,
            "edge_capacity": state.edge_capacity, "edge_occupancy": springs / state.edge_capacity,
            "candidate_slots": state.candidate_slots, "list_builds_while_timed": ws.list_builds - builds0,
            "bytes_per_node": mem / n, "sample_s": t_sample, "iterations_timed": iterations, "settle": settle}


def _state_bytes(state) -> int:
    arrays = (state.x, state.v, state.t, state.valence, state.clearance, state.edges, state.ids,
              state.candidates, state.candidate_count)
    return sum(a.capacity for a in arrays)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--scenes", default="cube,torus")
    ap.add_argument("--variants", default="graphs", help=f"comma list of {', '.join(VARIANTS)}")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--settle", type=int, default=300)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from warp_lattice.devices import resolve_device

    resolve_device(args.device)
    rows = []
    print(f"{'scene':<8} {'variant':<14} {'device':<22} {'N':>10} {'ms/it':>9} {'mean':>9} {'node-it/s':>10} "
          f"{'val':>5} {'builds':>6} {'B/node':>7}")
    for scene in args.scenes.split(","):
        for n in (int(float(x)) for x in args.sizes.split(",")):
            for variant in args.variants.split(","):
                r = bench_one(scene, n, args.device, variant, args.iterations, args.settle)
                rows.append(r)
                print(f"{scene:<8} {variant:<14} {r['device_name']:<22} {n:>10} {r['ms_per_iteration']:9.3f} "
                      f"{r['ms_mean']:9.3f} {r['node_iterations_per_s']:10.3g} {r['average_valence']:5.2f} "
                      f"{r['list_builds_while_timed']:>6} {r['bytes_per_node']:7.0f}", flush=True)
                if args.json:
                    with open(args.json, "w") as fh:
                        json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
