"""Time and size of the solid lattice, by method, on lattice files (export folders, JSON or USD).

    python bench/solid.py LATTICE [LATTICE ...] --methods boolean,sdf --radius 0.05 [--json out.json]
    python bench/solid.py --fcc 100,10000,100000 --methods sdf --device cuda --voxel 0.5

The strut radius is ``--radius`` times the lattice's mean strut length (nodes: the same radius); the sdf grid step is
``--voxel`` times the strut radius (default: the method's own, a third of it). ``--fcc`` adds FCC references of about
that many struts (perturbed by 5 % of the spacing, so no two struts are exactly parallel), made in the process. Each
row builds the solid once (the Warp kernels compiled beforehand by a small warm-up) and writes it as binary STL.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from warp_lattice.analysis.readers import read_lattice
from warp_lattice.lattice import Lattice
from warp_lattice.solid import SolidOptions, solidify
from warp_lattice.solid.writers import write_mesh


def warm_up(methods: list[str], device: str) -> None:
    tiny = Lattice(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1], [1, 2], [0, 2]]))
    for method in methods:
        solidify(tiny, SolidOptions(strut_radius=0.1, method=method), device)


def fcc(struts: int, seed: int = 1) -> Lattice:
    """The FCC reference of about ``struts`` struts (six a node) in the 1000-cube, nodes moved by 5 % of the spacing."""
    from warp_lattice.analysis.references import perturbed, reference_lattice

    lat = reference_lattice("fcc", 1000.0, target_nodes=max(4, struts // 6), envelope=False)
    lat = reference_lattice("fcc", 1000.0, target_nodes=max(4, round(lat.n_nodes * struts / lat.n_edges)),
                            envelope=False)  # the boundary's missing struts: once more, scaled
    return perturbed(lat, 0.05, seed)


def measure(path: str | Lattice, method: str, ratio: float, device: str, voxel: float | None = None) -> dict:
    lattice = path if isinstance(path, Lattice) else read_lattice(path)
    r = ratio * float(lattice.lengths().mean())
    options = SolidOptions(strut_radius=r, method=method, voxel=None if voxel is None else voxel * r)
    solid = solidify(lattice, options, device)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "part.stl"
        start = time.perf_counter()
        write_mesh(out, solid.vertices, solid.faces)
        write_s, size = time.perf_counter() - start, out.stat().st_size
    name = path if isinstance(path, str) else f"fcc {lattice.n_edges}"
    return {"lattice": name, "device": device, "nodes": lattice.n_nodes, "struts": lattice.n_edges, "strut_radius": r,
            **solid.summary(), "stl_bytes": size, "write_seconds": round(write_s, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lattices", nargs="*")
    ap.add_argument("--fcc", default="", help="comma-separated strut counts of FCC references to add")
    ap.add_argument("--voxel", type=float, default=None, help="sdf grid step / strut radius (default 1/3)")
    ap.add_argument("--methods", default="boolean,sdf")
    ap.add_argument("--radius", type=float, default=0.05, help="strut radius / mean strut length (default 0.05)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    methods = args.methods.split(",")
    warm_up(methods, args.device)
    rows = []
    inputs = list(args.lattices) + [fcc(int(k)) for k in args.fcc.split(",") if k]
    for path in inputs:
        for method in methods:
            row = measure(path, method, args.radius, args.device, args.voxel)
            rows.append(row)
            print(f"{row['struts']:>8,} struts  {method:<8} {row['seconds']:>9.2f} s  {row['triangles']:>11,} "
                  f"triangles  {row['stl_bytes'] / 1e6:>8.1f} MB STL  bodies {row['bodies']}  genus {row['genus']}",
                  flush=True)
            if args.json:
                args.json.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                                                 "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
