"""The command line's parser: every subcommand and its flags."""

from __future__ import annotations

import argparse
from pathlib import Path

from warp_lattice.cli.common import EPILOG


def _parser() -> argparse.ArgumentParser:
    import warp_lattice.cli

    ap = argparse.ArgumentParser(prog="warp-lattice", description=warp_lattice.cli.__doc__.splitlines()[0],
                                 epilog=EPILOG)
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="generate a lattice in a scene", epilog=EPILOG)
    run.add_argument("scene", help="built-in scene name (see `warp-lattice scenes`) or path to a scene TOML")
    run.add_argument("--nodes", "-n", type=int, help="number of nodes N (overrides the scene)")
    run.add_argument("--seed", type=int, help="random seed (overrides the scene)")
    run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="any parameter of the scene (repeatable), e.g. controller.pace=spacing")
    run.add_argument("--preset", metavar="NAME",
                     help="named parameter values over the scene file's, below --set: thesis (the defaults: the "
                          "thesis's pace and still test), fast (the spacing pace and adaptive waits; README "
                          "'Presets'), or a TOML file of sections")
    run.add_argument("--device", default="cpu", help="Warp device: cpu, cuda or cuda:N (default cpu)")
    run.add_argument("--graph", choices=("auto", "on", "off"), default="auto",
                     help="replay each iteration from captured graphs or launch its kernels one by one (off): the "
                          "same lattice; auto: graphs")
    run.add_argument("--resident", choices=("on", "off"), default="on",
                     help="with graphs, run the iterations in which nothing is due as loops resident on the device "
                          "(off: the host drives every iteration): the same lattice")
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
    run.add_argument("--max-iterations", type=int, help="stop (converged: false) after this many iterations "
                     "(default: 4 times the run's expected length, at least 400,000)")
    run.add_argument("--compressions", type=int, help="number of compressions (thesis: 3)")
    run.add_argument("--repair", action="store_true", help="try to repair a mesh that is not watertight")
    run.add_argument("--brace", choices=("on", "off", "skip"),
                     help="after the last compression add the fewest, shortest struts that make the final lattice "
                          "rigid (default: the scene's structure.brace, on); off keeps it as the method made it (its "
                          "mechanisms counted); skip checks nothing (structure.rigidity_check = false: minutes saved "
                          "at millions of nodes)")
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
