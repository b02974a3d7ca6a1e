"""The other subcommands: scenes, analyze, reference, solidify, experiment."""

from __future__ import annotations

from pathlib import Path

from warp_lattice.cli.common import _require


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
