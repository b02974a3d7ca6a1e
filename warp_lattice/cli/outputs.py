"""What ``warp-lattice run`` writes after the run: the report, the analyses, the figures, and the failures of any."""

from __future__ import annotations

import sys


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
    write_json(args.report, {**report_dict(result, scene, analyses), "preset": args.preset or None,
                             "reliability": _reliability(result),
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


def _reliability(result) -> dict:
    """The report's ``reliability`` entry: how the run ended and what the runtime checks found."""
    return {"interrupted_by": result.interrupted_by or None, "resumed_from": result.resumed_from or None,
            "checkpoint": result.checkpoint or None, "checkpoint_iteration": result.checkpoint_iteration or None,
            "invariants": result.invariants, "fault": result.fault}
