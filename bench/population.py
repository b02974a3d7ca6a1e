"""Time the thesis's population as one batch of worlds on one device: the experiment's simulation, without its
analysis, store or cluster.

    python bench/population.py --device cuda --json population.json
    python bench/population.py --device cpu --counts 4:40 --seeds 1
    python bench/population.py --device cuda --set controller.pace=spacing   # any parameter of every run

The 82 node counts x 5 seeds (410 runs, the cube) are the worlds of one stepper (``simulate_worlds``, the
experiment's default batch function: every world ends with its fill measures and bracing, as a run alone). Prints
the wall time, the runs that converged and the iterations a run; the JSON has the same, the device and the commit.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--counts", default="thesis")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--preset", default=None, help="named parameter values below --set (thesis, fast)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="any parameter of every run (repeatable), as warp-lattice experiment --set")
    args = ap.parse_args()
    import warp as wp

    from warp_lattice.devices import resolve_device
    from warp_lattice.experiment.batch import simulate_worlds
    from warp_lattice.experiment.counts import parse_counts, parse_seeds
    from warp_lattice.experiment.tasks import ExperimentConfig
    from warp_lattice.scene.presets import merged, preset_values
    from warp_lattice.scene.toml_input import parse_assignments

    device = str(resolve_device(args.device))
    tasks = ExperimentConfig(counts=parse_counts(args.counts), seeds=parse_seeds(args.seeds),
                             overrides=merged(preset_values(args.preset), parse_assignments(args.set))).tasks()
    t0 = time.perf_counter()
    results = simulate_worlds(tasks, device)
    wall = time.perf_counter() - t0
    iterations = [r.iterations for r in results]
    row = {"device": device, "device_name": wp.get_device(device).name, "runs": len(results),
           "converged": sum(r.converged for r in results), "wall_s": wall,
           "iterations_mean": statistics.mean(iterations), "iterations_max": max(iterations),
           "nodes": sum(t.nodes for t in tasks), "commit": _commit(), "set": list(args.set)}
    print(f"{row['runs']} runs ({row['nodes']:,} nodes) on {row['device_name']}: {wall:.1f} s, {row['converged']} "
          f"converged, {row['iterations_mean']:,.0f} iterations a run on average (at most {row['iterations_max']:,})")
    if args.json:
        args.json.write_text(json.dumps(row, indent=1) + "\n")
    return 0


def _commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, check=True).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


if __name__ == "__main__":
    sys.exit(main())
