"""USD output: the lattice as time samples, plus the envelope and the before/after states.

Layout (defaultPrim ``/Lattice``, Z up, integer time codes, one per sample)::

    /Lattice                      Xform; warp_lattice:iteration and warp_lattice:l0 time-sampled
    /Lattice/Envelope             Mesh (static, translucent)
    /Lattice/Nodes                Points: points, widths, ids, primvars:valence (time-sampled)
    /Lattice/Struts               BasisCurves linear: 2 points per strut, widths, per-strut displayColor,
                                  warp_lattice:nodeIndices int2[] (time-sampled)
    /Lattice/States/before_compression/{Nodes,Struts}   static snapshots
    /Lattice/States/after_compression/{Nodes,Struts}

pxr is imported here only, when a USD file is written.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..lattice import Lattice
from ..simulate import Recorder, Result, Snapshot

USD_SUFFIXES = (".usda", ".usdc", ".usd")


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


class UsdRecorder(Recorder):
    """Writes a USD stage (``.usda`` text or ``.usdc``/``.usd`` binary) of a run.

    The stage is built in memory and exported atomically (temporary file, then rename) at
    every before/after state, every ``save_every`` samples and at the end, so an
    interrupted run leaves a valid file.
    """

    def __init__(self, path: str | Path, frames_per_second: float = 24.0, save_every: int = 25):
        self.path = Path(path)
        self.fps = frames_per_second
        self.save_every = save_every
        self.frame = 0

    def begin(self, scene, result: Result) -> None:
        from pxr import Sdf, Usd, UsdGeom, Vt

        self._Sdf, self._UsdGeom, self._Vt = Sdf, UsdGeom, Vt
        self.stage = stage = Usd.Stage.CreateInMemory()
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, scene.params.envelope.meters_per_unit)
        stage.SetTimeCodesPerSecond(self.fps)
        stage.SetFramesPerSecond(self.fps)
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(0)
        root = UsdGeom.Xform.Define(stage, "/Lattice")
        stage.SetDefaultPrim(root.GetPrim())
        doc = f"warp_lattice: scene {scene.name}, {result.nodes} nodes, seed {result.seed}"
        stage.GetRootLayer().documentation = doc
        self.iteration_attr = root.GetPrim().CreateAttribute("warp_lattice:iteration", Sdf.ValueTypeNames.Int)
        self.l0_attr = root.GetPrim().CreateAttribute("warp_lattice:l0", Sdf.ValueTypeNames.Double)
        self.phase_attr = root.GetPrim().CreateAttribute("warp_lattice:phase", Sdf.ValueTypeNames.String)
        self.node_width = 0.08 * result.scale.spacing
        self.strut_width = 0.025 * result.scale.spacing
        env = scene.envelope
        mesh = UsdGeom.Mesh.Define(stage, "/Lattice/Envelope")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(env.vertices.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(env.faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(env.faces.ravel().astype(np.int32)))
        mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(env.bounds.astype(np.float32)))
        mesh.CreateDoubleSidedAttr(True)
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([(0.6, 0.7, 0.85)]))
        mesh.CreateDisplayOpacityAttr(Vt.FloatArray([0.15]))
        self.nodes, self.struts = self._define_lattice("/Lattice")
        for name, snap in result.states.items():  # states reached before begin (resume)
            self.state(name, snap)

    def _define_lattice(self, path: str):
        UsdGeom = self._UsdGeom
        nodes = UsdGeom.Points.Define(self.stage, f"{path}/Nodes")
        struts = UsdGeom.BasisCurves.Define(self.stage, f"{path}/Struts")
        struts.CreateTypeAttr(UsdGeom.Tokens.linear)
        struts.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
        return nodes, struts

    def _write(self, nodes, struts, lattice: Lattice, time) -> None:
        UsdGeom, Vt, Sdf = self._UsdGeom, self._Vt, self._Sdf
        pts = lattice.positions.astype(np.float32)
        n, e = lattice.n_nodes, lattice.n_edges
        node_widths = np.full(n, self.node_width, np.float32)
        nodes.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), time)
        nodes.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(node_widths), time)
        nodes.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(np.arange(n, dtype=np.int64)), time)
        nodes.GetExtentAttr().Set(UsdGeom.Points.ComputeExtent(Vt.Vec3fArray.FromNumpy(pts),
                                                               Vt.FloatArray.FromNumpy(node_widths)), time)
        pv = UsdGeom.PrimvarsAPI(nodes).CreatePrimvar("valence", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
        pv.Set(Vt.IntArray.FromNumpy(lattice.valence().astype(np.int32)), time)

        seg = pts[lattice.edges.ravel()] if e else np.zeros((0, 3), np.float32)
        strut_widths = np.full(2 * e, self.strut_width, np.float32)
        struts.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(seg), time)
        struts.GetCurveVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(e, 2, np.int32)), time)
        struts.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(strut_widths), time)
        struts.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        if e:
            struts.GetExtentAttr().Set(UsdGeom.Curves.ComputeExtent(Vt.Vec3fArray.FromNumpy(seg),
                                                                    Vt.FloatArray.FromNumpy(strut_widths)), time)
        color = struts.GetDisplayColorPrimvar()
        if not color:
            color = struts.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
        color.SetInterpolation(UsdGeom.Tokens.uniform)
        color.Set(Vt.Vec3fArray.FromNumpy(deviation_colors(lattice.lengths())), time)
        idx = struts.GetPrim().CreateAttribute("warp_lattice:nodeIndices", Sdf.ValueTypeNames.Int2Array)
        idx.Set(Vt.Vec2iArray.FromNumpy(lattice.edges.astype(np.int32)), time)

    def sample(self, snapshot: Snapshot) -> None:
        t = float(self.frame)
        self._write(self.nodes, self.struts, snapshot.lattice, t)
        self.iteration_attr.Set(int(snapshot.iteration), t)
        self.l0_attr.Set(float(snapshot.l0), t)
        self.phase_attr.Set(snapshot.phase, t)
        self.stage.SetEndTimeCode(t)
        self.frame += 1
        if self.frame % self.save_every == 0:
            self.save()

    def state(self, name: str, snapshot: Snapshot) -> None:
        from pxr import Usd

        path = f"/Lattice/States/{name}"
        xf = self._UsdGeom.Xform.Define(self.stage, path)
        xf.GetPrim().CreateAttribute("warp_lattice:iteration", self._Sdf.ValueTypeNames.Int).Set(snapshot.iteration)
        xf.GetPrim().CreateAttribute("warp_lattice:l0", self._Sdf.ValueTypeNames.Double).Set(snapshot.l0)
        nodes, struts = self._define_lattice(path)
        self._write(nodes, struts, snapshot.lattice, Usd.TimeCode.Default())
        self.save()

    def end(self, result: Result) -> None:
        self.save()

    def save(self) -> None:
        tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self.stage.GetRootLayer().Export(str(tmp))
        os.replace(tmp, self.path)
