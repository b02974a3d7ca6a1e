"""Time the whole default experiment: the thesis's 82 node counts x 5 seeds (410 runs), then its outputs.

    python bench/experiment.py --device cpu --workers 16 --json out.json
    python bench/experiment.py --device cuda --json out.json          # one worker per GPU
    python bench/experiment.py --counts 4:8 --seeds 1 --compressions 1  # a quick check

Runs ``warp_lattice.experiment.run_experiment`` on a local Dask cluster (one worker per device;
``--workers`` CPU workers) or on ``--scheduler``, into ``--out`` (default: a fresh temporary
folder, deleted afterwards unless ``--keep``), then times the outputs (tables, references,
figures, report) separately. The JSON has the wall times (s), runs per minute, per-run
simulation and analysis seconds and iterations (mean, median, max; the slowest runs), the
devices, the host and the git commit.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _stats(values: list[float]) -> dict:
    if not values:
        return {}
    return {"mean": statistics.fmean(values), "median": statistics.median(values), "max": max(values),
            "sum": sum(values)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--workers", type=int, help="local CPU workers (default 1) / at most this many GPUs")
    ap.add_argument("--counts", default="thesis")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("--compressions", type=int, help="override the thesis's 3 (quick checks only)")
    ap.add_argument("--scheduler", help="a running Dask scheduler instead of a local cluster")
    ap.add_argument("--batch-size", type=int, default=0, help="0: one batch per worker (worlds), 1 (each)")
    ap.add_argument("--batch-fn", help="worlds (default), each, or module:function of a batch simulation function")
    ap.add_argument("--out", type=Path, help="results folder (default: a temporary one)")
    ap.add_argument("--resume", action="store_true", help="continue --out (times only the runs still missing)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary results folder")
    ap.add_argument("--json", type=Path, help="write the timings here")
    args = ap.parse_args()

    from warp_lattice.experiment import ExperimentConfig, ResultsStore, parse_counts, parse_seeds, run_experiment
    from warp_lattice.experiment.outputs import write_outputs

    overrides = {"compression": {"count": args.compressions}} if args.compressions is not None else {}
    config = ExperimentConfig(counts=tuple(parse_counts(args.counts)), seeds=tuple(parse_seeds(args.seeds)),
                              overrides=overrides, device=args.device)
    out = args.out or Path(tempfile.mkdtemp(prefix="wl-experiment-")) / "results"
    t0 = time.perf_counter()
    run = run_experiment(config, out, resume=args.resume, scheduler=args.scheduler, workers=args.workers,
                         batch_fn=args.batch_fn, batch_size=args.batch_size, outputs=False, progress=print)
    runs_s = time.perf_counter() - t0
    store = ResultsStore(out)
    t1 = time.perf_counter()
    write_outputs(store, run.fingerprint, device=args.device, progress=print)
    outputs_s = time.perf_counter() - t1
    recs = list(store.records(run.fingerprint))
    sim = [r["wall_time_s"] for r in recs]
    slowest = sorted(recs, key=lambda r: -r["wall_time_s"])[:5]
    result = {
        "benchmark": "experiment", "commit": _commit(), "host": platform.node(), "cpus": os.cpu_count(),
        "device": args.device, "workers": args.workers, "scheduler": args.scheduler, "batch_size": args.batch_size,
        "batch_fn": args.batch_fn, "counts": list(config.counts), "seeds": list(config.seeds),
        "overrides": overrides, "runs": run.total, "ran": run.ran, "skipped": run.skipped, "failed": run.failed,
        "not_converged": run.not_converged, "wall_s": runs_s + outputs_s, "runs_wall_s": runs_s,
        "outputs_wall_s": outputs_s, "runs_per_minute": 60.0 * run.ran / runs_s if runs_s > 0 else None,
        "simulation_s": _stats(sim), "analysis_s": _stats([r["analysis_time_s"] for r in recs]),
        "iterations": _stats([float(r["iterations"]) for r in recs]),
        "slowest": [{"nodes": r["task"]["nodes"], "seed": r["task"]["seed"], "simulation_s": r["wall_time_s"],
                     "iterations": r["iterations"]} for r in slowest],
        "run_devices": sorted({str(r.get("device")) for r in recs}), "out": str(out),
    }
    print(f"\n{run.ran} runs in {runs_s:.0f} s ({result['runs_per_minute'] or 0:.1f} per minute), outputs "
          f"{outputs_s:.0f} s; simulation {result['simulation_s'].get('sum', 0):.0f} s summed over runs; "
          f"{len(run.failed)} failed batches, {len(run.not_converged)} not converged")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    if args.out is None and not args.keep:
        shutil.rmtree(out.parent, ignore_errors=True)
    return 0 if not run.failed and not run.not_converged else 1


if __name__ == "__main__":
    sys.exit(main())
