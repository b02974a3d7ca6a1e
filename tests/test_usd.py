"""USD output of a real run (cube, 8 nodes, to the end of the third compression), re-opened with pxr."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warp_lattice import load_scene, simulate
from warp_lattice.record.usd import UsdRecorder, deviation_colors

SUFFIXES = (".usda", ".usdc")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("usd")
    paths = {s: folder / f"cube8{s}" for s in SUFFIXES}
    scene = load_scene("cube").replace(simulation={"nodes": 8, "seed": 1}, output={"every": 2000})
    result = simulate(scene, "cpu", recorders=[UsdRecorder(p) for p in paths.values()])
    assert result.converged and set(result.states) == {"before_compression", "after_compression"}
    return scene, result, paths


@pytest.fixture(params=SUFFIXES)
def stage(request, run):
    return Usd.Stage.Open(str(run[2][request.param]))


def arr(attr, time=None):
    return np.asarray(attr.Get(Usd.TimeCode.Default() if time is None else time))


def test_file_formats(run):
    _, _, paths = run
    assert paths[".usda"].read_text().startswith("#usda 1.0")
    assert paths[".usdc"].read_bytes().startswith(b"PXR-USDC")


def test_stage_metadata(stage, run):
    scene, result, _ = run
    assert stage.GetDefaultPrim().GetPath() == "/Lattice"
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(scene.params.envelope.meters_per_unit)
    assert stage.GetTimeCodesPerSecond() == 24.0
    samples = len(result.log)
    assert samples == result.iterations // 2000 + 1
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, samples - 1.0)


def test_every_time_code_is_an_integer_in_range(stage, run):
    n = len(run[1].log)
    seen = set()
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            times = attr.GetTimeSamples()
            assert all(float(t).is_integer() and 0 <= t < n for t in times), attr.GetPath()
            seen.update(times)
    assert seen == set(map(float, range(n)))


def test_points_prim(stage, run):
    result = run[1]
    nodes = UsdGeom.Points(stage.GetPrimAtPath("/Lattice/Nodes"))
    assert nodes
    times = nodes.GetPointsAttr().GetTimeSamples()
    assert times == list(map(float, range(len(result.log))))
    valence = UsdGeom.PrimvarsAPI(nodes).GetPrimvar("valence")
    assert valence and valence.GetInterpolation() == UsdGeom.Tokens.vertex
    iteration = stage.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
    for t in times:
        pts = arr(nodes.GetPointsAttr(), t)
        assert pts.shape == (8, 3)
        np.testing.assert_array_equal(arr(nodes.GetIdsAttr(), t), np.arange(8))
        widths = arr(nodes.GetWidthsAttr(), t)
        assert widths.shape == (8,) and (widths > 0).all()
        lo, hi = arr(nodes.GetExtentAttr(), t)
        assert (lo <= pts.min(axis=0)).all() and (hi >= pts.max(axis=0)).all()
        edges = arr(stage.GetPrimAtPath("/Lattice/Struts").GetAttribute("warp_lattice:nodeIndices"), t)
        np.testing.assert_array_equal(arr(valence.GetAttr(), t), np.bincount(edges.ravel(), minlength=8))
        assert iteration.Get(t) == result.log[int(t)]["iteration"]
    np.testing.assert_allclose(arr(nodes.GetPointsAttr(), times[-1]), result.final.lattice.positions, rtol=1e-6)
    assert iteration.Get(times[-1]) == result.iterations


def test_basis_curves_prim(stage, run):
    result = run[1]
    nodes = UsdGeom.Points(stage.GetPrimAtPath("/Lattice/Nodes"))
    struts = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Lattice/Struts"))
    assert struts and struts.GetTypeAttr().Get() == UsdGeom.Tokens.linear
    idx_attr = struts.GetPrim().GetAttribute("warp_lattice:nodeIndices")
    assert str(idx_attr.GetTypeName()) == "int2[]"
    color = struts.GetDisplayColorPrimvar()
    assert color.GetInterpolation() == UsdGeom.Tokens.uniform
    assert struts.GetWidthsInterpolation() == UsdGeom.Tokens.vertex
    times = idx_attr.GetTimeSamples()
    assert len(times) == len(result.log)
    for t in times:
        edges = arr(idx_attr, t)
        e = len(edges)
        assert e > 0 and (edges[:, 0] < edges[:, 1]).all()
        np.testing.assert_array_equal(arr(struts.GetCurveVertexCountsAttr(), t), np.full(e, 2))
        pts, seg = arr(nodes.GetPointsAttr(), t), arr(struts.GetPointsAttr(), t)
        np.testing.assert_array_equal(seg, pts[edges.ravel()])
        assert arr(struts.GetWidthsAttr(), t).shape == (2 * e,)
        lengths = np.linalg.norm(pts[edges[:, 0]].astype(float) - pts[edges[:, 1]], axis=1)
        np.testing.assert_allclose(arr(color.GetAttr(), t), deviation_colors(lengths), atol=1e-5)
        lo, hi = arr(struts.GetExtentAttr(), t)
        assert (lo <= seg.min(axis=0)).all() and (hi >= seg.max(axis=0)).all()
    np.testing.assert_array_equal(arr(idx_attr, times[-1]), result.final.lattice.edges)


def test_envelope_mesh(stage, run):
    env = run[0].envelope
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Lattice/Envelope"))
    assert mesh
    np.testing.assert_allclose(arr(mesh.GetPointsAttr()), env.vertices, rtol=1e-6)
    np.testing.assert_array_equal(arr(mesh.GetFaceVertexCountsAttr()), np.full(len(env.faces), 3))
    np.testing.assert_array_equal(arr(mesh.GetFaceVertexIndicesAttr()), env.faces.ravel())
    np.testing.assert_allclose(arr(mesh.GetExtentAttr()), env.bounds, rtol=1e-6)
    assert not mesh.GetPointsAttr().GetTimeSamples()


@pytest.mark.parametrize("name", ["before_compression", "after_compression"])
def test_static_states(stage, run, name):
    snap = run[1].states[name]
    prim = next(p for p in stage.Traverse() if p.GetName() == name)
    assert prim.GetAttribute("warp_lattice:iteration").Get() == snap.iteration
    assert prim.GetAttribute("warp_lattice:l0").Get() == pytest.approx(snap.l0)
    nodes = UsdGeom.Points(prim.GetChild("Nodes"))
    struts = UsdGeom.BasisCurves(prim.GetChild("Struts"))
    assert nodes and struts
    for p in (nodes.GetPrim(), struts.GetPrim()):
        assert all(not a.GetTimeSamples() for a in p.GetAttributes()), f"{p.GetPath()} is not static"
    np.testing.assert_allclose(arr(nodes.GetPointsAttr()), snap.lattice.positions, rtol=1e-6)
    np.testing.assert_array_equal(arr(struts.GetPrim().GetAttribute("warp_lattice:nodeIndices")), snap.lattice.edges)
    assert len(snap.lattice.edges) == 12  # the cube, as in tests/test_cube8.py


def test_deviation_colors():
    c = deviation_colors(np.array([100.0, 100.0, 120.0, 80.0, 105.0]))
    assert c.shape == (5, 3) and c.dtype == np.float32 and ((c >= 0) & (c <= 1)).all()
    mean_c = deviation_colors(np.array([99.0, 101.0, 100.0]))[2]
    assert mean_c[1] > 0.7 and mean_c[1] > 3 * max(mean_c[0], mean_c[2])  # green at the mean
    assert c[2, 0] > 0.8 and c[2, 0] > c[2, 2]  # longer: red
    assert c[3, 2] > 0.8 and c[3, 2] > c[3, 0]  # shorter: blue
    assert deviation_colors(np.zeros(0)).shape == (0, 3)


def test_states_scope_is_typed(tmp_path):
    from pxr import Usd

    from warp_lattice import load_scene, simulate
    from warp_lattice.record.usd import UsdRecorder

    path = tmp_path / "s.usda"
    simulate(load_scene("cube").replace(simulation={"nodes": 8}, output={"every": 10**6}), "cpu",
             recorders=[UsdRecorder(path)])
    stage = Usd.Stage.Open(str(path))
    assert stage.GetPrimAtPath("/Lattice/States").GetTypeName() == "Scope"
