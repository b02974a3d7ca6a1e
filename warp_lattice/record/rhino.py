"""Rhino 3DM output through rhino3dm (McNeel's openNURBS; the ``rhino`` extra).

Layers: ``Nodes`` (a point per node), ``Struts`` (a line curve per strut) and ``Envelope`` (its mesh) of the final
lattice, and ``States::<state>::Nodes`` / ``::Struts`` for each state (before and after compression). Every object
carries user text: a node its ``id`` and ``valence``; a strut its ``node_i``, ``node_j``, ``length`` (scene units)
and ``deviation_pct`` (from the mean length of its lattice), and the colour of its deviation (green at the mean,
towards red longer and blue shorter, as in the USD) as object colour. The model's unit system is the scene's
``meters_per_unit``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_lattice.files import atomic_write
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import Envelope

UNITS = {1e-6: "Microns", 1e-3: "Millimeters", 1e-2: "Centimeters", 1e-1: "Decimeters", 1.0: "Meters",
         1e3: "Kilometers", 0.0254: "Inches", 0.3048: "Feet"}
"""Rhino unit systems by metres per unit; any other scale is written in metres (coordinates scaled)."""
LAYER_COLORS = {"Nodes": (30, 30, 30, 255), "Struts": (25, 204, 51, 255), "Envelope": (153, 178, 217, 255),
                "States": (128, 128, 128, 255)}


def _rhino():
    import rhino3dm

    return rhino3dm


def unit_system(meters_per_unit: float) -> tuple[str, float]:
    """(Rhino unit system name, factor applied to the coordinates)."""
    for m, name in UNITS.items():
        if abs(m - meters_per_unit) <= 1e-9 * m:
            return name, 1.0
    return "Meters", float(meters_per_unit)


class _Model:
    """A File3dm being filled: layers by path, objects with attributes."""

    def __init__(self, meters_per_unit: float):
        r = self.r = _rhino()
        self.file = r.File3dm()
        name, self.scale = unit_system(meters_per_unit)
        self.file.Settings.ModelUnitSystem = getattr(r.UnitSystem, name)
        self.layers: dict[str, int] = {}

    def layer(self, path: str) -> int:
        if path in self.layers:
            return self.layers[path]
        parent, _, name = path.rpartition("::")
        layer = self.r.Layer()
        layer.Name = name
        layer.Color = LAYER_COLORS.get(name, LAYER_COLORS["States"])
        if parent:
            layer.ParentLayerId = self.file.Layers.FindIndex(self.layer(parent)).Id
        self.layers[path] = self.file.Layers.Add(layer)
        return self.layers[path]

    def attributes(self, layer: int, name: str, text: dict, color=None):
        a = self.r.ObjectAttributes()
        a.LayerIndex, a.Name = layer, name
        for key, value in text.items():
            a.SetUserString(key, value)
        if color is not None:
            a.ObjectColor = color
            a.ColorSource = self.r.ObjectColorSource.ColorFromObject
        return a

    def point(self, p):
        return self.r.Point3d(*(float(c) * self.scale for c in p))

    def lattice(self, prefix: str, lattice: Lattice) -> None:
        from warp_lattice.record.usd import deviation_colors

        nodes, struts = self.layer(f"{prefix}Nodes"), self.layer(f"{prefix}Struts")
        valence = lattice.valence()
        for i, p in enumerate(lattice.positions):
            self.file.Objects.AddPoint(self.point(p), self.attributes(nodes, f"node {i}", {
                "id": str(i), "valence": str(int(valence[i]))}))
        lengths = lattice.lengths()
        mean = float(lengths.mean()) if len(lengths) else 0.0
        deviation = 100.0 * (lengths - mean) / mean if mean > 0 else np.zeros_like(lengths)
        colors = (255 * deviation_colors(lengths)).round().astype(int)
        for k, (i, j) in enumerate(lattice.edges):
            text = {"node_i": str(int(i)), "node_j": str(int(j)), "length": f"{lengths[k]:.9g}",
                    "deviation_pct": f"{deviation[k]:.6g}"}
            attrs = self.attributes(struts, f"strut {i}-{j}", text, (*colors[k].tolist(), 255))
            self.file.Objects.AddLine(self.point(lattice.positions[i]), self.point(lattice.positions[j]), attrs)

    def envelope(self, envelope: Envelope) -> None:
        mesh = self.r.Mesh()
        mesh.Vertices.UseDoublePrecisionVertices = True
        for p in envelope.vertices:
            mesh.Vertices.Add(*(float(c) * self.scale for c in p))
        for a, b, c in envelope.faces:
            mesh.Faces.AddFace(int(a), int(b), int(c))
        mesh.Normals.ComputeNormals()
        self.file.Objects.AddMesh(mesh, self.attributes(self.layer("Envelope"), "envelope", {
            "source": envelope.source}))


def write_3dm(path: str | Path, lattice: Lattice, states: dict[str, Lattice] | None = None,
              meters_per_unit: float = 0.001) -> Path:
    """Write ``lattice`` (and its envelope, and each of ``states`` under ``States``) as a Rhino 8 .3dm."""
    model = _Model(meters_per_unit)
    model.lattice("", lattice)
    for name, state in (states or {}).items():
        model.lattice(f"States::{name}::", state)
    if lattice.envelope is not None:
        model.envelope(lattice.envelope)
    path = Path(path)

    def write(tmp: Path, fh) -> None:
        if not model.file.Write(str(tmp), 8):
            raise OSError(f"rhino3dm could not write {str(path)!r}")

    atomic_write(path, write)
    return path
