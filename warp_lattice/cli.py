"""warp-lattice: run, scenes, analyze, solidify, reference, experiment, view (one subcommand each).

Exit status (``run``; the other commands use 0, 2, 3 and 130/143 alike):

- 0: the run converged (the last compression done, the lattice at rest);
- 1: it did not converge within ``max_iterations`` (the report says ``converged: false`` and its phase);
- 2: bad input, found before the run starts (one line on stderr: ``warp-lattice: error: ...``);
- 3: a runtime failure, a fault detected once the run was under way (a runtime invariant, a buffer that cannot
  grow, an output that cannot be written; one line, or a traceback for an internal error: please report it);
- 4: the run ended, but an output could not be written (a full disk, a folder that became read-only: one line
  per file, naming it and what survives of it; the other outputs, the report at least, are still written);
- 130 / 143 / 129: interrupted by SIGINT (Ctrl-C) / SIGTERM / SIGHUP; 141: stdout was closed before the command
  finished.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from warp_lattice.errors import LatticeError, RunFailure

EXIT_CONVERGED, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_OUTPUT_FAILED = 0, 1, 2, 3, 4
EXIT_SIGHUP, EXIT_SIGINT, EXIT_SIGPIPE, EXIT_SIGTERM = 129, 130, 141, 143
EPILOG = ("exit status: 0 converged, 1 not converged, 2 bad input (before the run), 3 runtime failure (during the "
          "run), 4 an output could not be written, 130/143/129 interrupted (SIGINT/SIGTERM/SIGHUP)")

def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="warp-lattice", description=__doc__.splitlines()[0], epilog=EPILOG)
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="generate a lattice in a scene", epilog=EPILOG)
    run.add_argument("scene", help="built-in scene name (see `warp-lattice scenes`) or path to a scene TOML")
    run.add_argument("--nodes", "-n", type=int, help="number of nodes N (overrides the scene)")
    run.add_argument("--seed", type=int, help="random seed (overrides the scene)")
    run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="any parameter of the scene (repeatable), e.g. controller.pace=spacing")
    run.add_argument("--device", default="cpu", help="Warp device: cpu, cuda or cuda:N (default cpu)")
    run.add_argument("--graph", choices=("auto", "on", "off"), default="auto",
                     help="replay each iteration from captured graphs or launch its kernels one by one (off): the "
                          "same lattice; auto: graphs")
    run.add_argument("--out", "-o", type=Path, help="USD output (.usda text, .usdc/.usd binary), or a Rhino .3dm of "
                                                    "the final lattice and the states (no timeline)")
    run.add_argument("--report", type=Path, help="report JSON output")
    run.add_argument("--export", type=Path, metavar="DIR", help="write nodes.csv, edges.csv, lattice.json, lattice.obj "
                                                                    "(and lattice.3dm with rhino3dm)")
    run.add_argument("--every", type=int, help="iterations between time samples and log rows")
    run.add_argument("--frames", type=int, help="aim at about this many time samples (sets --every after the run's "
                                                "expected length); ignored when --every is given")
    run.add_argument("--usd-budget", default="1G", metavar="SIZE",
                     help="the most the USD may take (default 1G; e.g. 500M, 5G, none): the run's samples are "
                          "thinned before the run to fit, and the timeline stops if the run outgrows it (the states "
                          "and the last sample are always written); --every/--frames are taken as asked")
    run.add_argument("--states-only", action="store_true",
                     help="USD without the timeline: the envelope, the before/after states and the final lattice "
                          "(for huge runs)")
    run.add_argument("--max-iterations", type=int, help="stop (converged: false) after this many iterations")
    run.add_argument("--compressions", type=int, help="number of compressions (thesis: 3)")
    run.add_argument("--repair", action="store_true", help="try to repair a mesh that is not watertight")
    run.add_argument("--brace", choices=("on", "off"),
                     help="after the last compression add the fewest, shortest struts that make the final lattice "
                          "rigid (default: the scene's structure.brace, on); off keeps it as the method made it")
    run.add_argument("--analyze", action="store_true",
                     help="measure the before/after states (geometry, topology, structure, rigidity) into the report")
    run.add_argument("--figures", type=Path, metavar="DIR", help="PNG figures of the before/after states")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress display")
    run.add_argument("--checkpoint", type=Path, metavar="FILE",
                     help="checkpoint file (.npz; default: beside --out or --report, NAME.ckpt.npz); written on "
                          "SIGINT/SIGTERM, every --checkpoint-every iterations, and at an unconverged end")
    run.add_argument("--checkpoint-every", type=int, metavar="K", help="write the full state every K iterations")
    run.add_argument("--resume", type=Path, metavar="FILE",
                     help="continue the run saved in this checkpoint (same scene and parameters; --max-iterations "
                          "and --every may change); an existing --out USD is continued")
    run.add_argument("--check-every", type=int, metavar="K",
                     help="iterations between checks for NaN/Inf in positions and velocities (default 100)")
    from warp_lattice.solid.command import add_arguments as _solid_arguments
    from warp_lattice.solid.command import add_solid_flags

    run.add_argument("--solid", type=Path, metavar="FILE",
                     help="also write the final lattice as a printable solid (.stl, .obj, .glb, .3mf; see solidify)")
    add_solid_flags(run, required=False)
    run.add_argument("--view", action="store_true",
                     help="show the run live in a browser (a local page; pause, resume, stop); needs the view extra")
    _view_flags(run)

    sub.add_parser("scenes", help="list the built-in scenes")

    view = sub.add_parser("view", help="show an output in a browser (USD with a time slider, lattice JSON, export "
                                       "folder); Ctrl-C closes it")
    view.add_argument("file", type=Path, help=".usda/.usdc/.usd, .json ({positions, edges}), or an --export folder")
    _view_flags(view)

    an = sub.add_parser("analyze", help="measure a lattice (USD from `run`, lattice JSON, or an export folder)")
    an.add_argument("file", type=Path, help=".usda/.usdc/.usd, .json ({positions, edges}), or a folder/CSV of --export")
    an.add_argument("--state", help="USD: before_compression, after_compression (default: the last time sample)")
    an.add_argument("--time", type=float, help="USD: a time code (the latest sample at or before it)")
    an.add_argument("--out", "-o", type=Path, help="analysis JSON output")
    an.add_argument("--figures", type=Path, metavar="DIR", help="write PNG figures here")
    _analysis_flags(an)

    sol = sub.add_parser("solidify", help="a printable solid of a lattice: struts as cylinders, nodes as balls, "
                                          "one watertight body (.stl, .obj, .glb, .3mf)", epilog=EPILOG)
    _solid_arguments(sol)

    ref = sub.add_parser("reference", help="an engineered FCC / HCP / SCP lattice that fits a cube")
    ref.add_argument("kind", choices=("fcc", "hcp", "scp"))
    ref.add_argument("--side", type=float, default=1000.0, help="cube side (default 1000)")
    size = ref.add_mutually_exclusive_group(required=True)
    size.add_argument("--per-side", type=int, help="nodes along one cube edge")
    size.add_argument("--nodes", "-n", type=int, help="the largest lattice of this kind with at most N nodes")
    ref.add_argument("--fit", choices=("span", "spheres"), default="span",
                     help="span: nodes span the cube; spheres: spheres of the strut diameter fit inside (App. I.1)")
    ref.add_argument("--layering", choices=("close_packed", "square", "cubic"), help="FCC orientation")
    ref.add_argument("--out", "-o", type=Path, help="lattice output: .json, .usda/.usdc/.usd, .obj or .3dm")
    ref.add_argument("--export", type=Path, metavar="DIR",
                     help="nodes.csv, edges.csv, lattice.json, lattice.obj (and lattice.3dm with rhino3dm)")
    ref.add_argument("--analyze", type=Path, metavar="JSON", help="also measure it and write the analysis here")
    ref.add_argument("--figures", type=Path, metavar="DIR", help="write PNG figures here")
    _analysis_flags(ref)

    from warp_lattice.experiment.command import add_arguments as _experiment_arguments

    exp = sub.add_parser("experiment", help="the thesis's experiment: a population of runs on Dask (resumable), "
                                            "tables, figures 13-32 and report.md")
    _experiment_arguments(exp)
    return ap


def _view_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, help="the page's port (default 8080, or the next free one)")
    p.add_argument("--host", default="127.0.0.1", help="the address served (default 127.0.0.1: this machine only)")


def _analysis_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", default="cpu", help="Warp device for the dynamic gravity test (default cpu)")
    p.add_argument("--no-structure", action="store_true", help="skip the dynamic gravity test")
    p.add_argument("--no-truss", action="store_true", help="skip the truss solve")
    p.add_argument("--no-rigidity", action="store_true", help="skip the rigidity rank")
    p.add_argument("--opensees", type=Path, metavar="DIR",
                   help="write the truss as an OpenSees Python script (DIR/model.py); with openseespy installed, "
                        "also solve it there and report the agreement")


def main(argv: list[str] | None = None) -> int:
    import signal

    from warp_lattice.engine.interrupts import (
        EXIT_CODES,
        SIGNALS,
        Interrupted,
        defer_signals,
        raise_on_signals,
        take_pending,
    )

    previous = {sig: signal.getsignal(sig) for sig in SIGNALS}
    xfsz = getattr(signal, "SIGXFSZ", None)  # a file-size limit (ulimit -f): the write fails with EFBIG instead
    previous_xfsz = signal.signal(xfsz, signal.SIG_IGN) if xfsz is not None and _main_thread() else None
    defer_signals()  # until the command is under way: a signal is noted, then answered with its line
    try:
        args = _parser().parse_args(argv)
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = _show_warning  # at once: a mesh warning should not wait for the end of the run
            if args.command == "run":  # the run takes the signals itself (stop after the iteration, checkpoint)
                code = _run(args)
            else:
                with raise_on_signals():
                    code = {"scenes": _scenes, "analyze": _analyze, "reference": _reference,
                            "experiment": _experiment, "solidify": _solidify,
                            "view": _view}[args.command](args)
        late = take_pending()  # a signal that a library swallowed: the command still ends as interrupted
        if late:
            print(f"warp-lattice: interrupted by {late}", file=sys.stderr)
            return EXIT_CODES.get(late, EXIT_SIGINT)
        return code
    except Interrupted as exc:
        take_pending()
        print(f"warp-lattice: interrupted by {exc.signal_name}", file=sys.stderr)
        return EXIT_CODES.get(exc.signal_name, EXIT_SIGINT)
    except RunFailure as exc:
        print(f"warp-lattice: error: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except LatticeError as exc:
        print(f"warp-lattice: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        late = take_pending()
        print(f"warp-lattice: interrupted{f' by {late}' if late else ''}", file=sys.stderr)
        return EXIT_CODES.get(late, EXIT_SIGINT)
    except BrokenPipeError:  # `... | head` closed stdout before the command was done
        from warp_lattice.progress import silence_stdout

        silence_stdout()
        return EXIT_SIGPIPE
    except Exception as exc:  # a bug: the traceback is for the report, the status is not 1 (that is "not converged")
        import traceback

        traceback.print_exc()
        print(f"warp-lattice: error: internal error ({type(exc).__name__}: {exc}); please report it with the "
              "traceback above", file=sys.stderr)
        return EXIT_RUN_FAILED
    finally:
        if _main_thread():
            for sig, handler in previous.items():
                if handler is not None:
                    signal.signal(sig, handler)
            if previous_xfsz is not None:
                signal.signal(xfsz, previous_xfsz)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """User warnings as one line ``warp-lattice: warning: ...``; other categories are dropped."""
    if issubclass(category, UserWarning):
        print(f"warp-lattice: warning: {message}", file=sys.stderr, flush=True)


def _require(what: str, modules: tuple[str, ...], extra: str) -> None:
    """One line, before any work, when an optional dependency of ``what`` is not installed."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise LatticeError(f"{what} needs {', '.join(missing)}, not installed here: pip install -e '.[{extra}]'")


def _scenes(args) -> int:
    from warp_lattice.scene.registry import builtin_scenes, load_scene

    rows = []
    for name in builtin_scenes():
        s = load_scene(name)
        e = s.params.envelope
        rows.append((name, e.mesh or f"primitive {e.primitive} {e.size:g}", str(s.params.simulation.nodes),
                     s.description))
    from warp_lattice.progress import print_lines

    widths = [max(len(r[i]) for r in rows + [("scene", "envelope", "nodes", "")]) for i in range(3)]
    print_lines([f"{'scene':<{widths[0]}}  {'envelope':<{widths[1]}}  {'nodes':>{widths[2]}}  description"]
                + [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}" for r in rows])
    return 0


def _run(args) -> int:
    """The run, and with --view its page from before the run until after its files (on a terminal, until Enter)."""
    try:
        code = _run_lattice(args)
    except BaseException:
        _close_view(args)
        raise
    live = getattr(args, "live", None)
    if live is not None and not args.quiet and sys.stdin is not None and sys.stdin.isatty():
        from warp_lattice.engine.interrupts import Interrupted, raise_on_signals, take_pending

        print(f"warp-lattice: the run is over; its view stays at {live.url}: Enter or Ctrl-C closes it",
              file=sys.stderr)
        try:
            with raise_on_signals():
                input()
        except (Interrupted, EOFError):
            take_pending()
    _close_view(args)
    return code


def _close_view(args) -> None:
    live = getattr(args, "live", None)
    if live is not None:
        args.live = None
        live.close()
        print(f"warp-lattice: {live.summary()}", file=sys.stderr)


def _start_view(args, scene):
    """The live view's feed and page (before the kernels compile: the page shows the run from its start)."""
    from warp_lattice.view.feed import LiveFeed
    from warp_lattice.view.live import LiveView

    feed = LiveFeed()
    title = f"warp-lattice: {scene.name}, {scene.params.simulation.nodes:,} nodes"
    args.live = LiveView(feed, args.host, args.port, title=title).start()
    print(f"warp-lattice: view at {args.live.url} (pause, resume and stop in its panel)", file=sys.stderr, flush=True)
    return feed


def _view(args) -> int:
    """``view FILE``: serve the file's lattice until Ctrl-C (then exit 0: closing the page is how a view ends)."""
    _require("view", ("viser",), "view")
    from warp_lattice.engine.interrupts import Interrupted, take_pending
    from warp_lattice.view.replay import FileView

    shown = FileView(args.file, args.host, args.port)
    print(f"warp-lattice: view of {args.file} ({shown.describe()}) at {shown.url}; Ctrl-C closes it",
          file=sys.stderr, flush=True)
    import threading

    try:
        threading.Event().wait()
    except Interrupted:
        take_pending()
    finally:
        shown.close()
    return 0


def _run_lattice(args) -> int:
    from warp_lattice.devices import resolve_device
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.files import check_writable, check_writable_dir
    from warp_lattice.progress import LiveProgress, print_summary, summary_rows
    from warp_lattice.record.report import ReportRecorder, report_dict
    from warp_lattice.record.usd_size import human
    from warp_lattice.scene.params import parse_assignments
    from warp_lattice.scene.registry import load_scene

    scene = load_scene(args.scene)
    for section, values in parse_assignments(args.set).items():  # the named flags below take precedence
        scene = scene.replace(**{section: values})
    overrides: dict[str, dict] = {"simulation": {}, "output": {}, "envelope": {}, "compression": {}, "structure": {}}
    if args.nodes is not None:
        overrides["simulation"]["nodes"] = args.nodes
    if args.seed is not None:
        overrides["simulation"]["seed"] = args.seed
    if args.max_iterations is not None:
        overrides["simulation"]["max_iterations"] = args.max_iterations
    if args.every is not None:
        overrides["output"]["every"] = args.every
    elif args.frames is not None and args.frames < 1:
        raise LatticeError(f"--frames = {args.frames} must be at least 1")
    if args.compressions is not None:
        overrides["compression"]["count"] = args.compressions
    if args.repair:
        overrides["envelope"]["repair"] = True
    if args.brace is not None:
        overrides["structure"]["brace"] = args.brace == "on"
    scene = scene.replace(**{k: v for k, v in overrides.items() if v})
    from warp_lattice.record.usd_size import expected_iterations, parse_size

    try:
        usd_budget = parse_size(args.usd_budget)
    except ValueError as exc:
        raise LatticeError(f"--usd-budget {exc}") from None
    if args.every is None and args.frames is not None:  # about F samples over the run's expected length
        scene = scene.replace(output={"every": max(1, expected_iterations(scene) // args.frames)})

    from warp_lattice.record.usd import USD_SUFFIXES

    args.rhino_out = args.out is not None and args.out.suffix.lower() == ".3dm"
    if args.out:
        check_writable(args.out, USD_SUFFIXES + (".3dm",))
    if args.rhino_out:
        _require("--out .3dm", ("rhino3dm",), "rhino")
    if args.report:
        check_writable(args.report, (".json",))
    if args.export:
        check_writable_dir(args.export)
    if args.figures:
        _require("--figures", ("matplotlib",), "analysis")
        check_writable_dir(args.figures)
    if args.analyze:
        _require("--analyze", ("scipy",), "analysis")
    if args.view:
        _require("--view", ("viser",), "view")
        if args.port is not None:
            from warp_lattice.view.server import check_port

            check_port(args.host, args.port)
    elif args.port is not None:
        raise LatticeError("--port is the page of --view: give --view too")
    policy, checks, saved = _reliability_options(args, scene)
    resolve_device(args.device)
    _ = scene.envelope  # validate the mesh before anything is allocated
    from warp_lattice.solid.command import check_before_run

    check_before_run(args, scene.envelope)
    from warp_lattice.scene.validate import preflight

    preflight(scene, args.device)  # float32 range and memory, before anything is allocated
    if saved is not None:
        from warp_lattice.engine.checkpoint import check_resumable

        check_resumable(saved, scene, args.resume)

    if not any((args.out, args.report, args.export, args.solid, args.figures, args.checkpoint, args.checkpoint_every)) \
            and not args.quiet:
        print("warp-lattice: note: no --out, --report or --export: this run writes no file, only the summary below",
              file=sys.stderr)
    recorders = []
    usd_plan = None
    if args.out and not args.rhino_out:
        from warp_lattice.record.usd import UsdRecorder
        from warp_lattice.record.usd_size import plan_usd

        usd_plan = plan_usd(scene, args.out.suffix, budget=usd_budget, timeline=not args.states_only,
                            explicit=args.every is not None or args.frames is not None)
        if not args.quiet:
            print(f"warp-lattice: {usd_plan.describe(args.out)}", file=sys.stderr)
        kept = {"stride": usd_plan.stride, "budget": usd_budget, "timeline": usd_plan.timeline}
        if usd_plan.explicit:  # as asked: no thinning and no cap
            kept["budget"] = None
        if saved is not None and args.out.is_file():
            from warp_lattice.record.usd_resume import AppendingUsdRecorder

            recorders.append(AppendingUsdRecorder.for_checkpoint(args.out, saved, **kept))
        else:
            recorders.append(UsdRecorder(args.out, **kept))
    args.usd_plan, args.usd_recorder = usd_plan, (recorders[0] if usd_plan is not None else None)
    if args.report:
        recorders.append(ReportRecorder(args.report))
    args.report_recorder = recorders[-1] if args.report else None
    feed = _start_view(args, scene) if args.view else None
    if feed is not None:
        recorders.append(feed)

    from warp_lattice.engine.interrupts import EXIT_CODES, Interrupted, take_pending
    from warp_lattice.errors import CheckpointError, InvariantError

    options = {"checks": checks, "checkpoint": policy, "resume": saved,
               "graph": {"auto": None, "on": True, "off": False}[args.graph], "watch": feed}
    late = take_pending()
    if late:  # a signal during the start-up: nothing was computed, nothing written
        raise Interrupted(late)
    try:
        show = not args.quiet and sys.stderr.isatty()
        if show:
            with LiveProgress() as bar:
                result = simulate(scene, args.device, recorders, progress=bar, **options)
        else:
            result = simulate(scene, args.device, recorders, **options)
    except InvariantError as exc:
        if args.report and exc.result is not None:
            try:
                _write_report(args, scene, exc.result, None, [])
            except OSError as write_error:  # the fault is the line to give; the report's failure goes with it
                raise RunFailure(f"{exc}; the report {str(args.report)!r} could not be written: "
                                 f"{_os_error(write_error)}") from exc
        raise
    except CheckpointError:  # the saved state, checked against the fresh one before any iteration: bad input
        raise
    except LatticeError as exc:  # the input was checked above: what fails from here on is the run (exit 3)
        raise RunFailure(f"run failed: {exc}") from exc
    except OSError as exc:
        raise RunFailure(f"run failed: {_os_error(exc)}") from exc
    from warp_lattice.engine.interrupts import raise_on_signals

    failed: list[dict] = []  # outputs that could not be written: one line each at the end, exit 4
    stage = ["the export"]  # what _after_run is doing, for the message if a signal stops it
    try:  # the run's files are whole by now; a signal here stops the extras with a message, not silently
        with raise_on_signals():
            if result.late_signal and not result.interrupted:  # it came while the files were written: stop here
                raise Interrupted(result.late_signal)
            if not result.late_signal:  # (a second press while an interrupted run closed: straight to its message)
                try:
                    _after_run(args, scene, result, stage, failed)
                except RunFailure:
                    raise
                except LatticeError as exc:
                    raise RunFailure(f"the run ended, then {stage[0]} failed: {exc}") from exc
    except Interrupted as exc:
        if result.late_signal:
            print(f"warp-lattice: interrupted by {exc.signal_name} while the run's files were written (they are "
                  "whole; nothing after the run was done)", file=sys.stderr)
            rec = args.report_recorder
            if rec is not None and rec.failure is not None:  # (not written again after the run)
                failed.append({**rec.failure, "what": "report",
                               "message": f"report {str(args.report)!r} could not be written: {rec.failure['error']}"})
        else:
            unanalysed = " without its analysis" if args.analyze and stage[0] in ("the analysis", "the report") else ""
            kept = f"; {args.report} holds the run{unanalysed}" if args.report else ""
            print(f"warp-lattice: interrupted by {exc.signal_name} after the run, in {stage[0]}{kept}",
                  file=sys.stderr)
        _print_failures(_failures(args, result, failed))
        return EXIT_CODES.get(exc.signal_name, 130)
    rows = summary_rows(report_dict(result, scene))
    usd = _usd_outcome(args)
    if usd:
        rows.append(("usd", f"{args.out} ({human(usd['bytes'])}, {usd['samples']:,} samples; planned about "
                            f"{human(usd['planned_bytes'])}, {usd['planned_samples']:,} samples)"))
    rows += [("rhino", str(args.out))] if args.rhino_out else []
    rows += [(label, str(path)) for label, path in (("report", args.report), ("export", args.export),
                                                    ("solid", args.solid), ("figures", args.figures)) if path]
    print_summary(rows)
    failures = _failures(args, result, failed)
    if result.interrupted:
        if result.checkpoint and "checkpoint" not in result.write_failures:
            kept = (f"state saved to {result.checkpoint} (iteration {result.checkpoint_iteration}); continue with "
                    f"the same command and --resume {result.checkpoint}")
        elif result.iterations == result.resumed_from:
            kept = "before the first iteration: nothing was computed"
        elif result.interrupted_by == "KeyboardInterrupt":
            kept = "no checkpoint: a second signal stopped the iteration midway, and a torn state is not kept"
        elif policy is None:
            kept = "no checkpoint (give --checkpoint FILE, --out or --report to keep the state)"
        else:
            kept = f"the checkpoint {str(policy.path)!r} could not be written"
        skipped = [flag for flag, asked in (("--analyze", args.analyze), ("--figures", args.figures)) if asked]
        if skipped:
            kept += f"; {' and '.join(skipped)} skipped (`warp-lattice analyze` runs them on the files)"
        print(f"warp-lattice: interrupted by {result.interrupted_by} at iteration {result.iterations}; {kept}",
              file=sys.stderr)
        _print_failures(failures)
        return EXIT_CODES.get(result.interrupted_by, 130)
    if failures:
        _print_failures(failures)
        return EXIT_OUTPUT_FAILED
    return 0 if result.converged else 1


def _failures(args, result, failed: list[dict]) -> list[dict]:
    """Every output that could not be written: the USD's recorder, the checkpoint, and those after the run."""
    out = []
    rec = getattr(args, "usd_recorder", None)
    if rec is not None and rec.failure is not None:
        out.append({**rec.failure, "what": "usd", "kept": rec.kept()})
    for what, info in result.write_failures.items():
        out.append({**info, "what": what})
    seen = {f["path"] for f in out}
    out += [f for f in failed if f["path"] not in seen]
    return out


def _print_failures(failures: list[dict]) -> None:
    for f in failures:
        kept = f" ({f['kept']})" if f.get("kept") else ""
        print(f"warp-lattice: error: {f['message']}{kept}", file=sys.stderr)


def _write_report(args, scene, result, analyses, failed: list[dict]) -> None:
    """The report, with how the run ended, its USD against the plan and which outputs could not be written."""
    from warp_lattice.record.report import report_dict, write_json

    usd = _usd_outcome(args)
    failures = _failures(args, result, failed)
    outputs = {what: str(path) for what, path in (("usd", args.out), ("report", args.report),
                                                     ("export", args.export), ("solid", args.solid),
                                                     ("figures", args.figures),
                                                     ("checkpoint", result.checkpoint or None)) if path}
    write_json(args.report, {**report_dict(result, scene, analyses), "reliability": _reliability(result),
                             **({"usd": usd} if usd else {}),
                             "outputs": {"paths": outputs, "failed": [{k: v for k, v in f.items()} for f in failures]}})


def _after_run(args, scene, result, stage: list[str], failed: list[dict]) -> None:
    """--export, --analyze (then the report again, with the analysis) and --figures, in that order; ``stage[0]``
    names the one under way. An interrupted run skips the analysis and the figures (they can take long; the
    user asked to stop): ``warp-lattice analyze`` runs them on its files later. An output that cannot be written
    is noted in ``failed`` and the others are still written (the report says which failed)."""
    from warp_lattice.errors import OutputError
    from warp_lattice.files import os_error_words

    def attempt(what: str, path, write) -> None:
        try:
            write()
        except (OSError, OutputError) as exc:
            error = str(exc) if isinstance(exc, OutputError) else os_error_words(exc)
            failed.append({"what": what, "path": str(path), "error": error,
                           "message": f"{what} {str(path)!r} could not be written: {error}"})

    analyses = None
    if args.export and result.final is not None:
        from warp_lattice.record.export import export_all

        final = result.braced or result.final  # the rigid frame the run ends with
        attempt("export", args.export, lambda: export_all(args.export, final.lattice,
                                                          scene.params.envelope.meters_per_unit))
    if getattr(args, "rhino_out", False) and result.final is not None:
        from warp_lattice.record.rhino import write_3dm

        stage[0] = "the Rhino file"
        states = {name: snap.lattice for name, snap in result.states.items()}
        final = result.braced or result.final
        attempt("rhino", args.out, lambda: write_3dm(args.out, final.lattice, states,
                                                     scene.params.envelope.meters_per_unit))
    if args.solid and result.final is not None:
        from warp_lattice.solid.command import options_from, write_solid

        stage[0] = "the solid"
        final = result.braced or result.final
        attempt("solid", args.solid, lambda: write_solid(args.solid, final.lattice, options_from(args),
                                                         args.device, scene.params.envelope.meters_per_unit))
    if args.analyze and result.states and not result.interrupted:
        from warp_lattice.analysis.summary import analyze_lattice

        stage[0], seed = "the analysis", scene.params.simulation.seed
        analyses = {name: analyze_lattice(snap.lattice, l0=snap.l0, device=args.device, seed=seed)
                    for name, snap in result.states.items()}
    if args.report:
        stage[0] = "the report"
        attempt("report", args.report, lambda: _write_report(args, scene, result, analyses, failed))
    if args.figures and not result.interrupted:
        from warp_lattice.figures import write_figures

        stage[0] = "the figures"

        def figures():
            for name, snap in result.states.items():
                write_figures(snap.lattice, args.figures, prefix=f"{name}_", title=f"{scene.name}, {result.nodes} "
                              f"nodes, seed {result.seed}, {name.replace('_', ' ')}")

        before = len(failed)
        attempt("figures", args.figures, figures)
        if args.report and len(failed) > before and not any(f["what"] == "report" for f in failed):
            attempt("report", args.report, lambda: _write_report(args, scene, result, analyses, failed))


def _usd_outcome(args) -> dict | None:
    """The report's ``usd`` entry: the file written against its plan (None without --out)."""
    plan, rec = getattr(args, "usd_plan", None), getattr(args, "usd_recorder", None)
    if plan is None or rec is None or not args.out.is_file():
        return None
    return {"path": str(args.out), "bytes": args.out.stat().st_size, "samples": rec.samples_written,
            "samples_received": rec.received, "stride": rec.stride, "timeline": rec.timeline,
            "budget_bytes": rec.budget, "budget_reached_at_iteration": rec.budget_hit_at,
            "planned_bytes": round(plan.total_bytes), "planned_samples": plan.samples,
            "planned_sample_bytes": round(plan.sample_bytes), "expected_iterations": plan.expected_iterations,
            "complete": rec.complete, "saved_iteration": rec.saved_iteration, "resumed_from": rec.resumed_from or None,
            "missing_iterations": getattr(rec, "missing", None) or None}


def _os_error(exc: OSError) -> str:
    """One line for an OSError: the file and the system's words."""
    where = f"{exc.filename!r}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


def _reliability_options(args, scene):
    """(checkpoint policy or None, invariant checks, the checkpoint to resume or None) from the run flags."""
    from warp_lattice.engine.checkpoint import read_checkpoint
    from warp_lattice.engine.simulate import CheckpointPolicy, Checks
    from warp_lattice.files import check_writable

    for flag, value in (("--checkpoint-every", args.checkpoint_every), ("--check-every", args.check_every)):
        if value is not None and value < 1:
            raise LatticeError(f"{flag} = {value} must be at least 1")
    checks = Checks(every=args.check_every) if args.check_every else Checks()
    if args.resume is not None and args.resume.suffix.lower() != ".npz":
        raise LatticeError(f"--resume {str(args.resume)!r}: a checkpoint is an .npz file (NAME.ckpt.npz)")
    path = args.checkpoint
    if path is None and args.resume is not None:
        path = args.resume
    if path is None:
        named = args.out or args.report
        if named is not None:  # the whole name but its suffix: cube.n200.usda and cube.n40.usda never share one
            from warp_lattice.files import fitting_name

            path = named.with_name(fitting_name(named.parent, named.stem, ".ckpt.npz"))
        elif args.checkpoint_every:
            path = Path(f"{scene.name}.ckpt.npz")
    saved = read_checkpoint(args.resume) if args.resume is not None else None  # an input: checked first
    policy = None
    if path is not None:
        check_writable(path, (".npz",))
        explicit = args.checkpoint is not None or bool(args.checkpoint_every)
        outputs = {k: v for k, v in (("usd", args.out), ("report", args.report), ("export", args.export)) if v}
        policy = CheckpointPolicy(path, every=args.checkpoint_every or 0, at_end=explicit, outputs=outputs)
    if saved is not None:
        _check_outputs_of(saved, args)
    return policy, checks, saved


def _check_outputs_of(saved, args) -> None:
    """A resume goes on with the outputs of the run it resumes: one that another run has written since (another
    run identity in its metadata) is refused, before anything is overwritten."""
    from warp_lattice.engine.checkpoint import CheckpointError

    if not saved.run_id:  # a checkpoint of an older version: nothing to compare
        return
    found = []
    if args.out is not None and args.out.is_file() and args.out.suffix.lower() != ".3dm":
        from warp_lattice.record.usd_resume import usd_run_id

        found.append(("USD", args.out, usd_run_id(args.out)))
    if args.report is not None and args.report.is_file():
        import json

        try:
            data = json.loads(args.report.read_text(encoding="utf-8"))
            found.append(("report", args.report, str(data.get("run_id") or "") if isinstance(data, dict) else ""))
        except (OSError, ValueError, RecursionError):
            found.append(("report", args.report, None))
    for what, path, run_id in found:
        if run_id and run_id != saved.run_id:
            raise CheckpointError(f"{what} {str(path)!r} was written by another run (run {run_id}) since the "
                                  f"checkpoint {str(args.resume)!r} (run {saved.run_id}) was saved: resuming would mix "
                                  "two runs in it; give another --out/--report, or remove the file")


def _reliability(result) -> dict:
    """The report's ``reliability`` entry: how the run ended and what the runtime checks found."""
    return {"interrupted_by": result.interrupted_by or None, "resumed_from": result.resumed_from or None,
            "checkpoint": result.checkpoint or None, "checkpoint_iteration": result.checkpoint_iteration or None,
            "invariants": result.invariants, "fault": result.fault}


def _measure(lattice, args, l0=None, title=""):
    """Analysis dict of ``lattice``; figures too when ``args.figures`` is set."""
    from warp_lattice.analysis.summary import analyze_lattice

    analysis = analyze_lattice(lattice, l0=l0, device=args.device, structure=not args.no_structure,
                               truss=not args.no_truss, rigidity=not args.no_rigidity)
    if args.opensees:
        from warp_lattice.analysis.opensees import cross_check, opensees_available, write_opensees

        script = write_opensees(args.opensees, lattice, title)
        analysis["opensees"] = {"script": str(script), **(cross_check(lattice, title) if opensees_available() else
                                                          {"skipped": "openseespy is not installed"})}
    if args.figures:
        from warp_lattice.figures import write_figures

        forces = None
        if not args.no_truss:
            from warp_lattice.analysis.truss import solve_truss

            solved = solve_truss(lattice)
            if not solved.get("mechanism"):
                forces = solved["self_weight"]["axial_forces"]
        write_figures(lattice, args.figures, title=title, axial_forces=forces, force_unit="N",
                      load_case="self-weight (steel tube struts, floor nodes pinned)")
    return analysis


def _analyze(args) -> int:
    from warp_lattice.analysis.readers import load_lattice
    from warp_lattice.devices import resolve_device
    from warp_lattice.files import check_writable, check_writable_dir
    from warp_lattice.record.report import write_json

    _require("analyze", ("scipy",), "analysis")
    if args.figures:
        _require("--figures", ("matplotlib",), "analysis")
    if args.out:
        check_writable(args.out, (".json",))
    for folder in (args.figures, args.opensees):
        if folder:
            check_writable_dir(folder)
    if not args.no_structure:
        resolve_device(args.device)
    loaded = load_lattice(args.file, state=args.state, time=args.time)
    what = loaded.state or (f"time {loaded.time:g}" if loaded.time is not None else "")
    analysis = _measure(loaded.lattice, args, l0=loaded.l0, title=f"{args.file.name} {what}".strip())
    analysis.setdefault("meta", {}).update({"source": str(args.file), "format": loaded.format, "state": loaded.state,
                                            "time": loaded.time, "iteration": loaded.iteration})
    if args.out:
        write_json(args.out, analysis)
    _print_analysis(analysis, args.out, args.figures)
    return 0


def _reference(args) -> int:
    _require("reference", ("scipy",), "analysis")
    if args.figures:
        _require("--figures", ("matplotlib",), "analysis")
    from warp_lattice.analysis.references import reference_lattice
    from warp_lattice.devices import resolve_device
    from warp_lattice.files import check_writable, check_writable_dir
    from warp_lattice.record.report import write_json

    suffixes = (".json", ".usda", ".usdc", ".usd", ".obj", ".3dm")
    if args.out:
        check_writable(args.out, suffixes)
    if args.analyze:
        check_writable(args.analyze, (".json",))
    for folder in (args.export, args.figures, args.opensees):
        if folder:
            check_writable_dir(folder)
    lattice = reference_lattice(args.kind, args.side, per_side=args.per_side, target_nodes=args.nodes, fit=args.fit,
                                layering=args.layering)
    if args.out:
        _write_lattice_file(args.out, lattice)
    if args.export:
        from warp_lattice.record.export import export_all

        export_all(args.export, lattice)
    analysis = None
    if args.analyze or args.figures or args.opensees:
        if not args.no_structure:
            resolve_device(args.device)
        analysis = _measure(lattice, args, title=f"{args.kind.upper()} reference, {lattice.n_nodes} nodes")
        if args.analyze:
            write_json(args.analyze, analysis)
    if analysis is not None:
        _print_analysis(analysis, args.analyze, args.figures, extra=[("output", str(args.out))] if args.out else [])
    else:
        from warp_lattice.analysis.basic import basic_measurements
        from warp_lattice.progress import print_summary

        m = basic_measurements(lattice)
        rows = [("reference", args.kind), ("nodes", str(m["nodes"])), ("struts", str(m["springs"])),
                ("3N-6", str(m["laman"])), ("average valence", f"{m['average_valence']:.3f}"),
                ("mean length", f"{m['mean_length']:.4g}"), ("deviation", _deviation_pct(m))]
        print_summary(rows + ([("output", str(args.out))] if args.out else []))
    return 0


def _deviation_pct(m: dict) -> str:
    """The mean absolute length deviation in %, float rounding (below 1e-6 of the mean length) shown as 0."""
    from warp_lattice.analysis.summary import NOISE

    if m["mean_length"] and abs(m["mean_abs_deviation"]) <= NOISE * abs(m["mean_length"]):
        return "0% (equal lengths, to float rounding)"
    return f"{m['mean_abs_deviation_pct']:.3g}%"


def _write_lattice_file(path: Path, lattice) -> None:
    suffix = path.suffix.lower()
    if suffix == ".json":
        from warp_lattice.record.export import write_lattice_json

        write_lattice_json(path, lattice)
    elif suffix == ".obj":
        from warp_lattice.record.export import write_obj

        write_obj(path, lattice)
    elif suffix == ".3dm":
        _require("--out .3dm", ("rhino3dm",), "rhino")
        from warp_lattice.record.rhino import write_3dm

        write_3dm(path, lattice)
    else:
        from warp_lattice.record.usd import write_lattice_usd

        write_lattice_usd(path, lattice)


def _print_analysis(analysis: dict, out, figures, extra=()) -> None:
    from warp_lattice.analysis.summary import summary_table_rows
    from warp_lattice.progress import print_summary

    rows = list(summary_table_rows(analysis)) + list(extra)
    rows += [(label, str(p)) for label, p in (("analysis", out), ("figures", figures)) if p]
    print_summary(rows)


def _solidify(args) -> int:
    from warp_lattice.solid.command import run_solidify

    return run_solidify(args)


def _experiment(args) -> int:
    _require("experiment", ("scipy", "matplotlib") if args.report_only else ("distributed", "scipy", "matplotlib"),
             "analysis,experiment")
    from warp_lattice.experiment.command import run_command

    return run_command(args)


if __name__ == "__main__":
    sys.exit(main())
