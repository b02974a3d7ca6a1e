"""Why the host loop wakes in the 410-run population (one batch of worlds): every resident run's stop bits, and
the controllers' events, probes, kicks and ends at each update the host reads.

    python bench/host_wakes.py --device cpu --json host_wakes.json

Prints the resident runs by why they stopped (``due``: the host's schedule; ``event``: a world's state to record,
end, probe or kick), the updates by what they held, and the wall time; the same in the JSON.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--counts", default="thesis")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()

    from warp_lattice.kernels import control as kc
    from warp_lattice.kernels import resident as kr

    from warp_lattice.engine import worlds as wmod
    from warp_lattice.experiment.batch import simulate_worlds
    from warp_lattice.experiment.counts import parse_counts, parse_seeds
    from warp_lattice.experiment.tasks import ExperimentConfig
    from warp_lattice.scene.presets import preset_values

    runs, updates = collections.Counter(), collections.Counter()
    run_resident, decided = wmod.Worlds.run_resident, wmod.Worlds._decided

    def counted_run(self, it, due):
        before = np.array(self.resident_stops)
        out = run_resident(self, it, due)
        if out is not None:
            why = np.array(self.resident_stops) - before
            runs["+".join(n for n, d in zip(kr.STOP_NAMES, why, strict=True) if d) or "none"] += 1
        return out

    def counted_decision(self, d):
        decided(self, d)
        act = self.running
        kicks = int(np.count_nonzero((np.asarray(d.kick_sigma) > 0) & act))
        if kicks:
            updates["with kicks"] += 1
            updates["kicks"] += kicks
        for _, e in d.events:
            updates[e] += 1
        if np.count_nonzero(self.control.done & act):
            updates["with a world done"] += 1
        probes = int(np.count_nonzero(self.control._si[:, kc.SI_PROBE]))
        if probes:
            updates["with probes"] += 1
            updates["probes"] += probes

    wmod.Worlds.run_resident, wmod.Worlds._decided = counted_run, counted_decision
    tasks = ExperimentConfig(counts=parse_counts(args.counts), seeds=parse_seeds(args.seeds),
                             overrides=preset_values(args.preset)).tasks()
    t0 = time.perf_counter()
    results = simulate_worlds(tasks, args.device)
    wall = time.perf_counter() - t0
    row = {"device": args.device, "runs": len(results), "wall_s": wall, "resident_runs": sum(runs.values()),
           "stopped_by": dict(runs), "updates": dict(updates),
           "iterations_max": max(r.iterations for r in results)}
    print(f"{len(results)} runs on {args.device}: {wall:.1f} s, {row['resident_runs']:,} resident runs")
    for name, n in sorted(runs.items(), key=lambda kv: -kv[1]):
        print(f"  stopped by {name:12s} {n:7,}")
    for name, n in sorted(updates.items(), key=lambda kv: -kv[1]):
        print(f"  updates: {name:22s} {n:7,}")
    if args.json:
        args.json.write_text(json.dumps(row, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
