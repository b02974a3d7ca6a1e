"""``warp-lattice run``: the run of one scene, its outputs and its reliability options (checkpoints, resume)."""

from __future__ import annotations

import sys
from pathlib import Path

from warp_lattice.cli.common import EXIT_OUTPUT_FAILED, _require
from warp_lattice.cli.outputs import _after_run, _failures, _os_error, _print_failures, _usd_outcome, _write_report
from warp_lattice.cli.view import _close_view, _start_view
from warp_lattice.errors import LatticeError, RunFailure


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


def _run_lattice(args) -> int:
    from warp_lattice.devices import resolve_device
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.files import check_writable, check_writable_dir
    from warp_lattice.progress import LiveProgress, print_summary, summary_rows
    from warp_lattice.record.report import ReportRecorder, report_dict
    from warp_lattice.record.usd_size import human
    from warp_lattice.scene.presets import merged, preset_values
    from warp_lattice.scene.registry import load_scene
    from warp_lattice.scene.toml_input import parse_assignments

    scene = load_scene(args.scene)
    # the preset, then --set over it; the named flags below take precedence
    for section, values in merged(preset_values(args.preset), parse_assignments(args.set)).items():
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
        overrides["structure"]["rigidity_check"] = args.brace != "skip"
    scene = scene.replace(**{k: v for k, v in overrides.items() if v})
    from warp_lattice.record.usd_size import parse_size
    from warp_lattice.scene.run_length import expected_iterations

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
        from warp_lattice.engine.resume_checks import check_resumable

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
               "graph": {"auto": None, "on": True, "off": False}[args.graph], "watch": feed,
               "resident": args.resident == "on"}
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


def _reliability_options(args, scene):
    """(checkpoint policy or None, invariant checks, the checkpoint to resume or None) from the run flags."""
    from warp_lattice.engine.checkpoint import read_checkpoint
    from warp_lattice.engine.result import CheckpointPolicy, Checks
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
