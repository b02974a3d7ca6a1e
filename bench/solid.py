"""Time and size of the solid lattice, by method, on lattice files (export folders, JSON or USD).

    python bench/solid.py LATTICE [LATTICE ...] --methods boolean,sdf --radius 0.05 [--json out.json]

The strut radius is ``--radius`` times the lattice's mean strut length (nodes: the same radius). Each row builds the
solid once (the Warp kernels compiled beforehand by a small warm-up) and writes it as binary STL.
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


def measure(path: str, method: str, ratio: float, device: str) -> dict:
    lattice = read_lattice(path)
    r = ratio * float(lattice.lengths().mean())
    solid = solidify(lattice, SolidOptions(strut_radius=r, method=method), device)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "part.stl"
        start = time.perf_counter()
        write_mesh(out, solid.vertices, solid.faces)
        write_s, size = time.perf_counter() - start, out.stat().st_size
    return {"lattice": path, "nodes": lattice.n_nodes, "struts": lattice.n_edges, "strut_radius": r,
            **solid.summary(), "stl_bytes": size, "write_seconds": round(write_s, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lattices", nargs="+")
    ap.add_argument("--methods", default="boolean,sdf")
    ap.add_argument("--radius", type=float, default=0.05, help="strut radius / mean strut length (default 0.05)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    methods = args.methods.split(",")
    warm_up(methods, args.device)
    rows = []
    for path in args.lattices:
        for method in methods:
            row = measure(path, method, args.radius, args.device)
            rows.append(row)
            print(f"{row['struts']:>8,} struts  {method:<8} {row['seconds']:>9.2f} s  {row['triangles']:>11,} "
                  f"triangles  {row['stl_bytes'] / 1e6:>8.1f} MB STL  bodies {row['bodies']}  genus {row['genus']}",
                  flush=True)
            if args.json:
                args.json.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                                                 "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
