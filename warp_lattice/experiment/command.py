"""``warp-lattice experiment``: its flags and its handler (the CLI only adds the sub-parser and calls here)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_lattice.errors import OutputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``experiment`` flags."""
    p.add_argument("--out", "-o", type=Path, required=True, help="results folder (created; resumable store)")
    p.add_argument("--device", default="cpu", help="cpu, cuda (one local worker per GPU) or cuda:K (default cpu)")
    p.add_argument("--seeds", default="5", help="number of seeds (1..K; thesis 5) or a list 1,3,7 / range a:b")
    p.add_argument("--counts", default="thesis", help="'thesis' (the 82 counts 4-240) or e.g. 4:30,40,64")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, help="local cluster: workers on cpu (default 1), at most this many GPUs")
    p.add_argument("--resume", action="store_true", help="continue the experiment in --out, skipping finished runs")
    p.add_argument("--report-only", action="store_true", help="rebuild tables, figures and report.md; run nothing")
    p.add_argument("--ablations", type=Path, metavar="DIR", help="a folder of ablation folders (each with its "
                   "ablation.toml): the report gets a section and a verdict figure per ablation")
    p.add_argument("--scene", default="cube", help="scene of every run (default: the thesis's cube)")
    p.add_argument("--every", type=int, help="iterations between log rows (default: the scene's, 500)")
    p.add_argument("--max-iterations", type=int, help="stop a run (converged: false) after this many iterations "
                   "(default: 4 times its expected length, at least 400,000)")
    p.add_argument("--compressions", type=int, help="compressions per run (thesis: 3)")
    p.add_argument("--preset", metavar="NAME",
                   help="named parameter values over the scene file's, below --set: thesis (the defaults) or fast "
                        "(the spacing pace and adaptive waits; README 'Presets'), or a TOML file of sections")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="a parameter of every run (repeatable), e.g. controller.kick_max_fraction=0.05 or "
                        "simulation.damping=0.99: one switch of an ablation, stated in the report")
    p.add_argument("--batch-size", type=int, default=0, help="runs per Dask task (default 0, for worlds: one batch "
                                                              "per GPU worker, about ten per CPU worker; 1 for each)")
    p.add_argument("--batch-fn", metavar="NAME|MODULE:FUNCTION", help="worlds (default: a batch's runs share "
                   "the launches), each (one simulate per run) or a function")
    p.add_argument("--no-truss", action="store_true", help="skip the truss solve of each state")
    p.add_argument("--no-rigidity", action="store_true", help="skip the rigidity rank of each state")


def run_command(args) -> int:
    """Exit status: 0 every run converged, 1 some did not or failed, 2 bad input (raised), 130 interrupted."""
    from warp_lattice.experiment.counts import parse_counts, parse_seeds
    from warp_lattice.experiment.outputs import write_outputs
    from warp_lattice.experiment.runner import run_experiment
    from warp_lattice.experiment.store import ResultsStore
    from warp_lattice.experiment.tasks import ExperimentConfig

    if args.report_only:
        from warp_lattice.devices import resolve_device

        resolve_device(args.device)  # Warp started quietly, as for a run
        store = ResultsStore(args.out)
        manifest = store.manifest()
        if manifest is None:
            raise OutputError(f"{str(args.out)!r} holds no experiment (no experiment.json)")
        write_outputs(store, manifest["fingerprint"], device=args.device, progress=print, ablations=args.ablations)
        return 0
    from warp_lattice.scene.presets import merged, preset_values
    from warp_lattice.scene.toml_input import parse_assignments

    overrides: dict[str, dict] = merged(preset_values(args.preset), parse_assignments(args.set))
    if args.every is not None:
        overrides.setdefault("output", {})["every"] = args.every
    if args.max_iterations is not None:
        overrides.setdefault("simulation", {})["max_iterations"] = args.max_iterations
    if args.compressions is not None:
        overrides.setdefault("compression", {})["count"] = args.compressions
    config = ExperimentConfig(scene=args.scene, counts=tuple(parse_counts(args.counts)),
                              seeds=tuple(parse_seeds(args.seeds)), overrides=overrides, device=args.device,
                              truss=not args.no_truss, rigidity=not args.no_rigidity)
    config.parameters()  # bad scene or parameter values: one line now, not on a worker
    if args.ablations is not None:
        from warp_lattice.experiment.ablations import load_ablations

        load_ablations(args.ablations)  # a bad folder: one line now, not after the runs
    if not args.scheduler:
        from warp_lattice.devices import resolve_device

        resolve_device(args.device)
    run = run_experiment(config, args.out, resume=args.resume, scheduler=args.scheduler, workers=args.workers,
                         batch_fn=args.batch_fn, batch_size=args.batch_size, ablations=args.ablations,
                         progress=print)
    print(f"{run.ran} runs done now, {run.skipped} already there, {len(run.failed)} batches failed, "
          f"{len(run.not_converged)} runs not converged; {run.wall_s:.0f} s; results in {args.out}")
    for line in run.failed:
        print(f"  failed: {line}", file=sys.stderr)
    return 0 if not run.failed and not run.not_converged else 1
