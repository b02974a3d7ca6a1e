"""The USD stage of a lattice: its prims, looks and colours (:class:`LatticeStage`), the layer export, and a static
stage of one lattice (:func:`write_lattice_usd`). The layout is in :mod:`warp_lattice.record.usd`'s docstring.

pxr is imported here only, when a USD file is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_lattice.errors import OutputError
from warp_lattice.lattice import Lattice


def deviation_colors(lengths: np.ndarray, span: float = 0.1) -> np.ndarray:
    """(E, 3) float32 RGB: green at the mean length, towards blue (shorter) and red (longer).

    ``span`` is the relative deviation that reaches full blue or red.
    """
    if len(lengths) == 0:
        return np.zeros((0, 3), np.float32)
    mean = lengths.mean()
    r = np.clip((lengths - mean) / (span * mean if mean > 0 else 1.0), -1.0, 1.0)
    green = np.array([0.1, 0.8, 0.2])
    red, blue = np.array([0.9, 0.15, 0.1]), np.array([0.15, 0.3, 0.95])
    w = np.abs(r)[:, None]
    target = np.where(r[:, None] > 0, red, blue)
    return ((1 - w) * green + w * target).astype(np.float32)


NODE_COLOR = (0.12, 0.12, 0.12)
"""The nodes' displayColor (near black, as in the figures)."""
FALLBACK_COLOR = (0.5, 0.5, 0.5)
"""What the lattice material shows where a prim has no displayColor."""
ENVELOPE_COLOR, ENVELOPE_OPACITY = (0.6, 0.7, 0.85), 0.15


class LatticeStage:
    """An in-memory USD stage in the layout above, saved atomically to ``path``."""

    def __init__(self, path: str | Path, meters_per_unit: float, spacing: float, documentation: str = "",
                 frames_per_second: float = 24.0):
        from pxr import Sdf, Usd, UsdGeom, Vt

        self._Sdf, self._Usd, self._UsdGeom, self._Vt = Sdf, Usd, UsdGeom, Vt
        self.path = Path(path)
        self.stage = stage = Usd.Stage.CreateInMemory()
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
        stage.SetTimeCodesPerSecond(frames_per_second)
        stage.SetFramesPerSecond(frames_per_second)
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(0)
        self.root = UsdGeom.Xform.Define(stage, "/Lattice").GetPrim()
        stage.SetDefaultPrim(self.root)
        stage.GetRootLayer().documentation = documentation
        self.node_width = 0.08 * spacing
        self.strut_width = 0.025 * spacing

    def attribute(self, prim, name: str, type_name: str):
        return prim.CreateAttribute(name, getattr(self._Sdf.ValueTypeNames, type_name))

    def looks(self):
        """The two materials under ``/Lattice/Looks`` (defined on first use): (lattice, envelope)."""
        if getattr(self, "_looks", None) is None:
            self._looks = (self._material("Lattice", color=None, opacity=1.0, roughness=0.45),
                           self._material("Envelope", color=ENVELOPE_COLOR, opacity=ENVELOPE_OPACITY, roughness=0.2))
        return self._looks

    def _material(self, name: str, color, opacity: float, roughness: float):
        """A UsdPreviewSurface material; ``color`` None: the diffuse colour is the prim's displayColor primvar."""
        from pxr import Gf, UsdShade

        Sdf = self._Sdf
        self._UsdGeom.Scope.Define(self.stage, "/Lattice/Looks")
        path = f"/Lattice/Looks/{name}"
        material = UsdShade.Material.Define(self.stage, path)
        surface = UsdShade.Shader.Define(self.stage, f"{path}/PreviewSurface")
        surface.CreateIdAttr("UsdPreviewSurface")
        diffuse = surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
        if color is None:
            reader = UsdShade.Shader.Define(self.stage, f"{path}/DisplayColor")
            reader.CreateIdAttr("UsdPrimvarReader_float3")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
            reader.CreateInput("fallback", Sdf.ValueTypeNames.Float3).Set(Gf.Vec3f(*FALLBACK_COLOR))
            diffuse.ConnectToSource(reader.CreateOutput("result", Sdf.ValueTypeNames.Float3))
        else:
            diffuse.Set(Gf.Vec3f(*color))
        surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
        if opacity < 1.0:
            surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(opacity)
        material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
        return material

    def _bind(self, prim, material) -> None:
        from pxr import UsdShade

        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)

    def write_envelope(self, env) -> None:
        UsdGeom, Vt = self._UsdGeom, self._Vt
        mesh = UsdGeom.Mesh.Define(self.stage, "/Lattice/Envelope")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(env.vertices.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(env.faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(env.faces.ravel().astype(np.int32)))
        mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(env.bounds.astype(np.float32)))
        mesh.CreateDoubleSidedAttr(True)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreatePurposeAttr(UsdGeom.Tokens.guide)  # a viewer's guide, never in a render over the lattice
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([ENVELOPE_COLOR]))
        mesh.CreateDisplayOpacityAttr(Vt.FloatArray([ENVELOPE_OPACITY]))
        self._bind(mesh.GetPrim(), self.looks()[1])

    def define_lattice(self, path: str, n: int | None = None):
        """A Points prim ``{path}/Nodes`` and a linear BasisCurves prim ``{path}/Struts``, bound to the lattice's
        material, with what does not change between samples: one constant width each, the nodes' colour and,
        with ``n``, their ids."""
        UsdGeom, Vt = self._UsdGeom, self._Vt
        material = self.looks()[0]
        nodes = UsdGeom.Points.Define(self.stage, f"{path}/Nodes")
        nodes.CreateWidthsAttr(Vt.FloatArray([self.node_width]))
        nodes.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        nodes.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([NODE_COLOR]))
        if n is not None:
            nodes.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(n, dtype=np.int64)))
        self._bind(nodes.GetPrim(), material)
        struts = UsdGeom.BasisCurves.Define(self.stage, f"{path}/Struts")
        struts.CreateTypeAttr(UsdGeom.Tokens.linear)
        struts.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
        struts.CreateWidthsAttr(Vt.FloatArray([self.strut_width]))
        struts.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        struts.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
        self._bind(struts.GetPrim(), material)
        return nodes, struts

    def write_lattice(self, nodes, struts, lattice: Lattice, time=None) -> None:
        """Author the lattice on the two prims, at ``time`` (None: the default, unsampled value): what changes
        between samples (positions, valences, the struts, their colours and extents)."""
        UsdGeom, Vt, Sdf = self._UsdGeom, self._Vt, self._Sdf
        if time is None:
            time = self._Usd.TimeCode.Default()
        pts = lattice.positions.astype(np.float32)
        n, e = lattice.n_nodes, lattice.n_edges
        if not nodes.GetIdsAttr().HasAuthoredValue():
            nodes.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(n, dtype=np.int64)))
        nodes.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), time)
        nodes.GetExtentAttr().Set(_extent(pts, self.node_width), time)
        pv = UsdGeom.PrimvarsAPI(nodes).CreatePrimvar("valence", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
        pv.Set(Vt.IntArray.FromNumpy(lattice.valence().astype(np.int32)), time)

        seg = pts[lattice.edges.ravel()] if e else np.zeros((0, 3), np.float32)
        struts.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(seg), time)
        struts.GetCurveVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(e, 2, np.int32)), time)
        if e:
            struts.GetExtentAttr().Set(_extent(seg, self.strut_width), time)
        color = struts.GetDisplayColorPrimvar()
        if not color:
            color = struts.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
        color.SetInterpolation(UsdGeom.Tokens.uniform)
        color.Set(Vt.Vec3fArray.FromNumpy(deviation_colors(lattice.lengths())), time)
        idx = struts.GetPrim().CreateAttribute("warp_lattice:nodeIndices", Sdf.ValueTypeNames.Int2Array)
        idx.Set(Vt.Vec2iArray.FromNumpy(lattice.edges.astype(np.int32)), time)

    def states_scope(self) -> None:
        """``/Lattice/States``: present in the stage, invisible (a viewer draws the animation, not three lattices
        on top of each other; make a state visible to see it)."""
        scope = self._UsdGeom.Scope.Define(self.stage, "/Lattice/States")
        scope.CreateVisibilityAttr(self._UsdGeom.Tokens.invisible)

    def save(self) -> None:
        """Export the stage atomically (:func:`export_layer`)."""
        export_layer(self.stage.GetRootLayer(), self.path)


def export_layer(layer, path: str | Path) -> None:
    """Write a USD layer to ``path`` through :func:`~warp_lattice.files.atomic_write` (a unique temporary
    name beside it, then a rename): text layers are written by Python (an error is the system's one line), binary
    ones by the USD library, whose errors are cut to their cause. Raises OSError naming ``path``."""
    from warp_lattice.files import atomic_write, os_error_line

    path = Path(path)
    if path.suffix.lower() == ".usda":
        try:
            text = layer.ExportToString()
        except Exception as exc:  # pxr's Tf errors
            raise OutputError(f"USD {str(path)!r} cannot be written: {os_error_line(exc)}") from None
        atomic_write(path, lambda tmp, fh: fh.write(text.encode()))
        return

    def export(tmp: Path, fh) -> None:
        try:
            ok = layer.Export(str(tmp))
        except Exception as exc:  # pxr's Tf errors: many lines of C++ context; the cause is one of them
            raise OSError(None, os_error_line(exc), str(path)) from None
        if not ok:
            raise OutputError(f"USD {str(path)!r} cannot be written (the USD library refused {tmp.name!r})")

    atomic_write(path, export)


def _extent(points: np.ndarray, width: float):
    """The extent (lower, upper corner) of points drawn ``width`` wide, as UsdGeom computes it."""
    from pxr import Vt

    half = np.float32(width / 2)
    return Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0) - half, points.max(axis=0) + half]))


def write_lattice_usd(path: str | Path, lattice: Lattice, *, meters_per_unit: float = 0.001,
                      documentation: str = "warp_lattice") -> None:
    """A static stage of one lattice (``/Lattice/Nodes``, ``/Lattice/Struts``, the envelope if known)."""
    lengths = lattice.lengths()
    spacing = float(lengths.mean()) if len(lengths) else 1.0
    out = LatticeStage(path, meters_per_unit, spacing, documentation)
    if lattice.envelope is not None:
        out.write_envelope(lattice.envelope)
    nodes, struts = out.define_lattice("/Lattice", lattice.n_nodes)
    out.write_lattice(nodes, struts, lattice)
    out.save()
