"""CPU against CUDA on complete runs: the same scenes and seeds on both devices, measurements side by side.

    python bench/agreement.py --nodes 100 --seeds 1:6 --json agreement.json

Single runs diverge after a few hundred iterations (float32 rounding differs between the two
compilers and the dynamics amplify it; see tests/test_device_agreement.py for the first 200
iterations), so a converged run agrees in distribution, not node for node: the table gives each
run's iterations, springs, average valence and deviation after compression on each device, and
the means over the seeds with their difference.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from warp_lattice.engine.simulate import simulate  # noqa: E402
from warp_lattice.scene.registry import load_scene  # noqa: E402

KEYS = ("springs", "average_valence", "mean_abs_deviation_pct")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cube")
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--seeds", default="1:6", help="a:b (b excluded)")
    ap.add_argument("--devices", default="cpu,cuda")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    a, b = (int(k) for k in args.seeds.split(":"))
    devices = args.devices.split(",")
    rows = []
    for seed in range(a, b):
        scene = load_scene(args.scene).replace(simulation={"nodes": args.nodes, "seed": seed})
        for dev in devices:
            r = simulate(scene, dev, handle_signals=False)
            m = r.states["after_compression"].measurements() if "after_compression" in r.states else {}
            rows.append({"device": dev, "seed": seed, "iterations": r.iterations, "converged": r.converged,
                         **{k: m.get(k) for k in KEYS}})
            print(f"{dev:<6} seed {seed:<3} {r.iterations:>7} it  converged {r.converged!s:<5} "
                  + "  ".join(f"{k} {m.get(k, float('nan')):.4g}" for k in KEYS), flush=True)
    means = {}
    for dev in devices:
        sel = [r for r in rows if r["device"] == dev and r["converged"]]
        means[dev] = {k: float(np.mean([r[k] for r in sel])) if sel else None for k in ("iterations", *KEYS)}
    print(f"\nmeans over seeds {a}..{b - 1}, {args.nodes} nodes:")
    for k in ("iterations", *KEYS):
        vals = [means[d][k] for d in devices]
        print(f"  {k:<18} " + "  ".join(f"{d} {v:.4g}" for d, v in zip(devices, vals, strict=True))
              + (f"  difference {vals[1] - vals[0]:+.3g}" if len(vals) == 2 and None not in vals else ""))
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "means": means}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
