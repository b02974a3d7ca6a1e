"""``warp-lattice solidify`` and ``run --solid``: the flags, their checks, and the solid written to a file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warp_lattice.errors import SolidError
from warp_lattice.lattice import Lattice
from warp_lattice.solid.options import DEFAULT_SEGMENTS, METHODS, SolidOptions, check_options
from warp_lattice.solid.writers import SUFFIXES


def add_solid_flags(p: argparse.ArgumentParser, required: bool) -> None:
    """The solid's dimensions and method (shared by ``solidify`` and ``run --solid``)."""
    p.add_argument("--strut-radius", type=float, required=required, metavar="R",
                   help="radius of every strut's cylinder, scene units" + ("" if required else " (with --solid)"))
    p.add_argument("--node-radius", type=float, metavar="R2", help="radius of every node's ball (default R)")
    p.add_argument("--shell", type=float, metavar="T",
                   help="join the lattice to a skin of thickness T on the envelope's inside (implies --clip)")
    p.add_argument("--clip", action="store_true", help="cut the solid to the envelope")
    p.add_argument("--solid-method", choices=METHODS, default="boolean",
                   help="boolean (default): exact union of prisms and balls (manifold3d); sdf: marching cubes of the "
                        "signed distance of capsules and balls (Warp; rounded joints, many more triangles)")
    p.add_argument("--segments", type=int, default=DEFAULT_SEGMENTS,
                   help=f"sides of a strut's prism, boolean method (default {DEFAULT_SEGMENTS})")
    p.add_argument("--voxel", type=float, metavar="H", help="grid step of the signed distance (default: the smallest "
                                                            "radius or thickness / 3)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("lattice", type=Path, help=".usda/.usdc/.usd from `run`, lattice JSON, or an export folder/CSV")
    p.add_argument("--out", "-o", type=Path, required=True, help=f"solid output: {', '.join(SUFFIXES)}")
    p.add_argument("--state", help="USD: before_compression, after_compression (default: the last time sample)")
    p.add_argument("--time", type=float, help="USD: a time code (the latest sample at or before it)")
    p.add_argument("--envelope", metavar="MESH|SCENE",
                   help="the envelope to clip to or put the skin on, where the lattice file holds none: a mesh file "
                        "or a scene name/TOML")
    p.add_argument("--device", default="cpu", help="Warp device of the signed-distance method (default cpu)")
    add_solid_flags(p, required=True)


def options_from(args) -> SolidOptions:
    return SolidOptions(strut_radius=args.strut_radius, node_radius=args.node_radius, shell=args.shell,
                        clip=bool(args.clip), method=args.solid_method, segments=args.segments, voxel=args.voxel)


def check_before_run(args, envelope) -> None:
    """``run --solid``: the flags checked against the envelope before the run (the lattice will lie inside it)."""
    if args.solid is None:
        for flag in ("strut_radius", "node_radius", "shell", "voxel"):
            if getattr(args, flag) is not None:
                raise SolidError(f"--{flag.replace('_', '-')} is a --solid option: give --solid FILE too")
        return
    from warp_lattice.files import check_writable

    check_writable(args.solid, SUFFIXES)
    if args.strut_radius is None:
        raise SolidError("--solid needs --strut-radius R")
    check_options(options_from(args), Lattice(envelope.vertices, [], envelope))


def _envelope(spec: str):
    from warp_lattice.scene.envelope import load_envelope
    from warp_lattice.scene.registry import MESH_SUFFIXES, load_scene

    if Path(spec).suffix.lower() in MESH_SUFFIXES + (".3dm",):
        return load_envelope(spec)
    return load_scene(spec).envelope


def _meters_per_unit(path: Path) -> float:
    """A USD's ``metersPerUnit``; 0.001 (the scenes' default) for the other formats."""
    if path.suffix.lower() in (".usd", ".usda", ".usdc"):
        from pxr import Usd, UsdGeom

        stage = Usd.Stage.Open(str(path))
        return float(UsdGeom.GetStageMetersPerUnit(stage))
    return 0.001


def write_solid(path: Path, lattice: Lattice, options: SolidOptions, device="cpu", meters_per_unit=0.001):
    """Build the solid and write it; returns the :class:`~warp_lattice.solid.Solid`."""
    from warp_lattice.solid import solidify
    from warp_lattice.solid.writers import write_mesh

    solid = solidify(lattice, options, device)
    write_mesh(path, solid.vertices, solid.faces, meters_per_unit)
    return solid


def describe(solid, path: Path) -> list[tuple[str, str]]:
    """Summary rows of a written solid."""
    s = solid.summary()
    how = f"{s['method']} ({s['segments']} sides)" if s["method"] == "boolean" else \
        f"{s['method']} (grid step {s['grid_step']:.4g})"
    return [("solid", f"{path} ({path.stat().st_size / 1e6:.2f} MB)"), ("method", how),
            ("triangles", f"{s['triangles']:,}"), ("volume", f"{s['volume']:.6g}"),
            ("bodies", str(s["bodies"])), ("genus", str(s["genus"])), ("time", f"{s['seconds']:.2f} s")]


def run_solidify(args) -> int:
    from warp_lattice.analysis.readers import load_lattice
    from warp_lattice.devices import resolve_device
    from warp_lattice.files import check_writable
    from warp_lattice.progress import print_summary

    check_writable(args.out, SUFFIXES)
    options = options_from(args)
    if options.method != "boolean":
        resolve_device(args.device)
    loaded = load_lattice(args.lattice, state=args.state, time=args.time)
    lattice = loaded.lattice
    if args.envelope:
        lattice = Lattice(lattice.positions, lattice.edges, _envelope(args.envelope))
    check_options(options, lattice)  # every flag, before any geometry
    try:
        solid = write_solid(args.out, lattice, options, args.device, _meters_per_unit(args.lattice))
    except OSError as exc:
        from warp_lattice.errors import OutputError
        from warp_lattice.files import os_error_words

        raise OutputError(f"solid {str(args.out)!r} could not be written: {os_error_words(exc)}") from None
    rows = [("lattice", f"{args.lattice} ({lattice.n_nodes:,} nodes, {lattice.n_edges:,} struts)")]
    print_summary(rows + describe(solid, args.out))
    if solid.bodies != 1:
        print(f"warp-lattice: warning: the solid is {solid.bodies} separate bodies (the lattice is not connected)",
              file=sys.stderr)
    return 0
