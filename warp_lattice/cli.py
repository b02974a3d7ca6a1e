"""Command line: ``warp-lattice run | scenes``. Errors are one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from .errors import LatticeError


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="warp-lattice", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="generate a lattice in a scene")
    run.add_argument("scene", help="built-in scene name (see `warp-lattice scenes`) or path to a scene TOML")
    run.add_argument("--nodes", "-n", type=int, help="number of nodes N (overrides the scene)")
    run.add_argument("--seed", type=int, help="random seed (overrides the scene)")
    run.add_argument("--device", default="cpu", help="Warp device: cpu, cuda or cuda:N (default cpu)")
    run.add_argument("--out", "-o", type=Path, help="USD output (.usda text, .usdc/.usd binary)")
    run.add_argument("--report", type=Path, help="report JSON output")
    run.add_argument("--export", type=Path, metavar="DIR", help="write nodes.csv, edges.csv, lattice.json, lattice.obj")
    run.add_argument("--every", type=int, help="iterations between time samples and log rows")
    run.add_argument("--frames", type=int, help="aim at about this many time samples (sets --every after the run's "
                                                "expected length); ignored when --every is given")
    run.add_argument("--max-iterations", type=int, help="stop (converged: false) after this many iterations")
    run.add_argument("--compressions", type=int, help="number of compressions (thesis: 3)")
    run.add_argument("--repair", action="store_true", help="try to repair a mesh that is not watertight")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress display")

    sub.add_parser("scenes", help="list the built-in scenes")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            code = {"run": _run, "scenes": _scenes}[args.command](args)
            for w in caught:
                if issubclass(w.category, UserWarning):
                    print(f"warp-lattice: warning: {w.message}", file=sys.stderr)
        return code
    except LatticeError as exc:
        print(f"warp-lattice: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warp-lattice: interrupted", file=sys.stderr)
        return 130


def _scenes(args) -> int:
    from .scene import builtin_scenes, load_scene

    rows = []
    for name in builtin_scenes():
        s = load_scene(name)
        e = s.params.envelope
        rows.append((name, e.mesh or f"primitive {e.primitive} {e.size:g}", str(s.params.simulation.nodes),
                     s.description))
    widths = [max(len(r[i]) for r in rows + [("scene", "envelope", "nodes", "")]) for i in range(3)]
    print(f"{'scene':<{widths[0]}}  {'envelope':<{widths[1]}}  {'nodes':>{widths[2]}}  description")
    for r in rows:
        print(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}")
    return 0


def _run(args) -> int:
    from .devices import resolve_device
    from .progress import LiveProgress, print_summary, summary_rows
    from .record.files import check_writable, check_writable_dir
    from .record.report import ReportRecorder, report_dict
    from .scene import load_scene
    from .simulate import simulate

    scene = load_scene(args.scene)
    overrides: dict[str, dict] = {"simulation": {}, "output": {}, "envelope": {}, "compression": {}}
    if args.nodes is not None:
        overrides["simulation"]["nodes"] = args.nodes
    if args.seed is not None:
        overrides["simulation"]["seed"] = args.seed
    if args.max_iterations is not None:
        overrides["simulation"]["max_iterations"] = args.max_iterations
    if args.every is not None:
        overrides["output"]["every"] = args.every
    elif args.frames is not None:
        if args.frames < 1:
            raise LatticeError(f"--frames = {args.frames} must be at least 1")
        overrides["output"]["every"] = max(1, 40_000 // args.frames)
    if args.compressions is not None:
        overrides["compression"]["count"] = args.compressions
    if args.repair:
        overrides["envelope"]["repair"] = True
    scene = scene.replace(**{k: v for k, v in overrides.items() if v})

    from .record.usd import USD_SUFFIXES

    if args.out:
        check_writable(args.out, USD_SUFFIXES)
    if args.report:
        check_writable(args.report, (".json",))
    if args.export:
        check_writable_dir(args.export)
    resolve_device(args.device)
    _ = scene.envelope  # validate the mesh before anything is allocated

    recorders = []
    if args.out:
        from .record.usd import UsdRecorder

        recorders.append(UsdRecorder(args.out))
    if args.report:
        recorders.append(ReportRecorder(args.report))

    show = not args.quiet and sys.stderr.isatty()
    if show:
        with LiveProgress(scene.params.simulation.max_iterations, scene.params.compression.count) as bar:
            result = simulate(scene, args.device, recorders, progress=bar)
    else:
        result = simulate(scene, args.device, recorders)
    if args.export and result.final is not None:
        from .record.export import export_all

        export_all(args.export, result.final.lattice)
    rows = summary_rows(report_dict(result, scene))
    rows += [(label, str(path)) for label, path in (("usd", args.out), ("report", args.report),
                                                    ("export", args.export)) if path]
    print_summary(rows)
    if result.interrupted:
        return 130
    return 0 if result.converged else 1


if __name__ == "__main__":
    sys.exit(main())
