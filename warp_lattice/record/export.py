"""Plain exports of a lattice: nodes.csv / edges.csv, lattice JSON, OBJ (lines)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from warp_lattice.files import atomic_write_text
from warp_lattice.lattice import Lattice


def write_csv(folder: str | Path, lattice: Lattice) -> tuple[Path, Path]:
    """``nodes.csv`` (id, x, y, z, valence) and ``edges.csv`` (i, j, length) in ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n = lattice.n_nodes
    nodes = np.column_stack([np.arange(n), lattice.positions, lattice.valence()])
    buf = io.StringIO()
    buf.write("id,x,y,z,valence\n")
    np.savetxt(buf, nodes, fmt=["%d", "%.9g", "%.9g", "%.9g", "%d"], delimiter=",")
    atomic_write_text(folder / "nodes.csv", buf.getvalue())
    buf = io.StringIO()
    buf.write("i,j,length\n")
    edges = np.column_stack([lattice.edges, lattice.lengths()])
    np.savetxt(buf, edges, fmt=["%d", "%d", "%.9g"], delimiter=",")
    atomic_write_text(folder / "edges.csv", buf.getvalue())
    return folder / "nodes.csv", folder / "edges.csv"


def read_csv(folder: str | Path) -> Lattice:
    """The lattice of a ``nodes.csv`` / ``edges.csv`` pair."""
    folder = Path(folder)
    nodes = np.loadtxt(folder / "nodes.csv", delimiter=",", skiprows=1, ndmin=2)
    edges = np.loadtxt(folder / "edges.csv", delimiter=",", skiprows=1, ndmin=2)
    order = np.argsort(nodes[:, 0])
    return Lattice(nodes[order, 1:4], edges[:, :2].astype(np.int32) if len(edges) else np.zeros((0, 2), np.int32))


def write_lattice_json(path: str | Path, lattice: Lattice) -> None:
    """``{"positions": [[x, y, z], ...], "edges": [[i, j], ...]}``."""
    atomic_write_text(path, json.dumps({"positions": lattice.positions.tolist(), "edges": lattice.edges.tolist()}))


def write_obj(path: str | Path, lattice: Lattice) -> None:
    """Wavefront OBJ: one ``v`` per node and one ``l`` (line) per strut."""
    buf = io.StringIO()
    buf.write("# warp_lattice\n")
    np.savetxt(buf, lattice.positions, fmt="v %.9g %.9g %.9g")
    np.savetxt(buf, lattice.edges + 1, fmt="l %d %d")
    atomic_write_text(path, buf.getvalue())


def export_all(folder: str | Path, lattice: Lattice, meters_per_unit: float = 0.001) -> list[Path]:
    """nodes.csv, edges.csv, lattice.json and lattice.obj in ``folder``, and lattice.3dm where rhino3dm is installed
    (the ``rhino`` extra)."""
    import importlib.util

    folder = Path(folder)
    paths = list(write_csv(folder, lattice))
    write_lattice_json(folder / "lattice.json", lattice)
    write_obj(folder / "lattice.obj", lattice)
    paths += [folder / "lattice.json", folder / "lattice.obj"]
    if importlib.util.find_spec("rhino3dm") is not None:
        from warp_lattice.record.rhino import write_3dm

        paths.append(write_3dm(folder / "lattice.3dm", lattice, meters_per_unit=meters_per_unit))
    return paths
