"""Warp's deterministic mode: its cost per iteration, and whether two runs from one start are bit-identical.

    python bench/determinism.py --device cuda --nodes 1000000 --modes off,run-to-run,gpu-to-gpu --json det.json

The pass that needs it is the scatter pass (springs written through an atomic slot counter, forces
accumulated with float atomic adds: both orders vary from run to run on a GPU). For each mode, two
Steppers start from the same nodes in the 1000-cube at l0 = 1.1 L / N^(1/3) (as ``bench/step.py``)
and run ``--settle`` + ``--iterations`` iterations; the last ``--iterations`` are timed with device
synchronisation (median). ``identical``: the two runs' positions and velocities are bit for bit the same
after every iteration, and their springs after the last. The default gather pass is shown once (mode off)
for comparison: it sums its forces in fixed point, so it is deterministic without the mode.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def run_pair(n: int, device: str, force_pass: str, settle: int, iterations: int) -> dict:
    import warp as wp

    from warp_lattice.iteration import StepConstants, Stepper, sample_inside
    from warp_lattice.scale import run_scale
    from warp_lattice.scene import load_scene
    from warp_lattice.state import LatticeState

    dev = wp.get_device(device)
    scene = load_scene("cube").replace(simulation={"nodes": n, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    pos = sample_inside(env, n, np.random.default_rng(1), dev)
    consts = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                           sc.spacing)
    skin = 0.25 if force_pass == "gather" else 0.0
    steppers = [Stepper(LatticeState(pos, dev, edge_capacity=int(sim.edge_capacity_per_node * n)), env, consts,
                        force_pass=force_pass, verlet_skin=skin, reorder_every=1) for _ in range(2)]
    l0, top = 1.1 * sc.spacing, float(env.bounds[1, 2])
    mv = [0.0, 0.0]
    identical, first_difference, times = True, None, []
    for it in range(settle + iterations):
        for k, st in enumerate(steppers):
            wp.synchronize_device(dev)
            t = time.perf_counter()
            mv[k] = 2.0 * st.step(l0, top, mv[k]).springs / n
            wp.synchronize_device(dev)
            if it >= settle:
                times.append(time.perf_counter() - t)
        a, b = steppers
        last = it == settle + iterations - 1  # the sorted spring sets (a sort of ~5 N pairs) once, at the end
        if identical and not (np.array_equal(a.state.positions(), b.state.positions())
                              and np.array_equal(a.state.v.numpy(), b.state.v.numpy())
                              and (not last or np.array_equal(a.springs_now(), b.springs_now()))):
            identical, first_difference = False, it
    ms = 1e3 * statistics.median(times)
    return {"nodes": n, "device_name": dev.name, "force_pass": force_pass, "ms_per_iteration": ms,
            "node_iterations_per_s": n / (ms * 1e-3), "identical": identical, "first_difference": first_difference,
            "iterations": settle + iterations, "timed": iterations}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--nodes", type=int, default=100000)
    ap.add_argument("--modes", default="off,run-to-run")
    ap.add_argument("--settle", type=int, default=20)
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--json", default="")
    args = ap.parse_args()

    from warp_lattice.devices import resolve_device, set_deterministic

    resolve_device(args.device)
    rows: list[dict] = []

    def report(row: dict) -> None:
        """Print a row as soon as it is measured and rewrite the JSON, so a cut-off run keeps what it had."""
        if not rows:
            head = f"{'pass':8} {'mode':11} {'N':>9} {'ms/it':>8} {'vs off':>7} {'identical':>9}"
            print(f"{head}  ({row['device_name']})", flush=True)
        base = next((r["ms_per_iteration"] for r in rows + [row]
                     if r["mode"] == "off" and r["force_pass"] == "scatter"), None)
        row["relative_to_off"] = row["ms_per_iteration"] / base if base and row["force_pass"] == "scatter" else None
        rows.append(row)
        rel = f"{row['relative_to_off']:6.2f}x" if row["relative_to_off"] else "      -"
        same = "yes" if row["identical"] else f"no (it {row['first_difference']})"
        print(f"{row['force_pass']:8} {row['mode']:11} {row['nodes']:>9} {row['ms_per_iteration']:8.3f} {rel} "
              f"{same:>9}", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=2))

    report({"mode": "off", **run_pair(args.nodes, args.device, "gather", args.settle, args.iterations)})
    modes = args.modes.split(",")
    for mode in ["off"] + [m for m in modes if m != "off"] if "off" in modes else modes:
        set_deterministic(mode)
        run_pair(min(args.nodes, 1000), args.device, "scatter", 2, 1)  # compile the mode's modules untimed
        report({"mode": mode, **run_pair(args.nodes, args.device, "scatter", args.settle, args.iterations)})
    set_deterministic("off")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
