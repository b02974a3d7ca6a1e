"""Batched worlds: time per iteration against the number of worlds, beside the same runs one by one.

    python bench/worlds.py --device cpu --worlds 1,10,100,410 --nodes 100 --json worlds.json
    python bench/worlds.py --device cuda --worlds 1,100,410,1000

B worlds of ``--nodes`` nodes each (cube of side 1000, seeds 1..B) grow from l0 = 0 through the
thesis's controller for ``--settle`` iterations, then ``--iterations`` more are timed (the controller
included, one synchronisation per iteration). The single-run column times one world with the
stepper and controller of one world for the same iterations and multiplies by B: what B runs one
after the other would cost. Columns: B, total nodes, ms per batched iteration, world-iterations per
second, the one-by-one estimate and the speed-up, list builds per iteration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--worlds", default="1,10,100")
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--settle", type=int, default=1500)
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    import warp as wp

    from warp_lattice.devices import resolve_device
    from warp_lattice.engine.control import DeviceControl
    from warp_lattice.engine.controller import Controller
    from warp_lattice.engine.draws import stream_key
    from warp_lattice.engine.iteration import StepConstants, sample_inside
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper, WorldSpec
    from warp_lattice.scene.registry import load_scene
    from warp_lattice.scene.scale import run_scale

    dev = resolve_device(args.device)
    scene = load_scene("cube").replace(simulation={"nodes": args.nodes})
    p, sim, env = scene.params, scene.params.simulation, scene.envelope
    scale = run_scale(p, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          scale.spacing, sim.sign_mode)
    band = (p.controller.valence_min, p.controller.valence_max)

    def controller(seed: int) -> Controller:
        return Controller(p.controller, p.compression, scale, pad_top=500.0, pad_bottom=0.0,
                          key=stream_key(seed))

    def one_by_one() -> float:
        rng = np.random.default_rng(1)
        st = Stepper.one(LatticeState(sample_inside(env, args.nodes, rng, dev), dev, 16 * args.nodes), env, const,
                         band)
        c, mv = DeviceControl([controller(1)], dev), 0.0
        t = 0.0
        for it in range(args.settle + args.iterations):
            if it == args.settle:
                wp.synchronize_device(dev)
                t = time.perf_counter()
            s = st.step_one(c.l0_of(), c.pad_of(), mv)
            mv = 2.0 * s.springs / args.nodes
            d = c.update(st.stats)
            if d.kick_sigma[0] > 0:
                st.kick(d.kick_sigma[0], d.kick_seed[0])
        return (time.perf_counter() - t) / args.iterations

    single = one_by_one()
    rows = []
    print(f"{'B':>6} {'nodes':>8} {'ms/it':>9} {'world-it/s':>11} {'one by one ms':>14} {'speed-up':>9} "
          f"{'builds/it':>9}  ({dev.name})")
    for b in (int(k) for k in args.worlds.split(",")):
        specs = [WorldSpec(sample_inside(env, args.nodes, np.random.default_rng(seed), dev), env, const, band)
                 for seed in range(1, b + 1)]
        ws = Stepper(specs, dev, 16 * args.nodes * b)
        bc = DeviceControl([controller(seed) for seed in range(1, b + 1)], dev)
        mv = np.zeros(b)
        t, builds = 0.0, 0
        for it in range(args.settle + args.iterations):
            if it == args.settle:
                wp.synchronize_device(dev)
                t, builds = time.perf_counter(), ws.list_builds
            s = ws.step(bc.l0, bc.pad, mv)
            mv = 2.0 * s.springs / args.nodes
            d = bc.update(ws.stats)
            if np.any(d.kick_sigma > 0):
                ws.kick(d.kick_sigma, d.kick_seed)
        dt = (time.perf_counter() - t) / args.iterations
        row = {"device": args.device, "device_name": dev.name, "worlds": b, "nodes_per_world": args.nodes,
               "total_nodes": b * args.nodes, "ms_per_iteration": dt * 1e3, "world_iterations_per_s": b / dt,
               "one_by_one_ms": single * b * 1e3, "speed_up": single * b / dt,
               "list_builds_per_iteration": (ws.list_builds - builds) / args.iterations}
        rows.append(row)
        print(f"{b:>6} {b * args.nodes:>8} {dt * 1e3:9.3f} {b / dt:11.3g} {single * b * 1e3:14.3f} "
              f"{single * b / dt:9.2f} {row['list_builds_per_iteration']:9.2f}", flush=True)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
