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
    np.testing.assert_array_equal(arr(nodes.GetIdsAttr()), np.arange(8))  # static: N does not change
    assert not nodes.GetIdsAttr().GetTimeSamples() and not nodes.GetWidthsAttr().GetTimeSamples()
    assert nodes.GetWidthsInterpolation() == UsdGeom.Tokens.constant
    widths = arr(nodes.GetWidthsAttr())
    assert widths.shape == (1,) and widths[0] > 0
    for t in times:
        pts = arr(nodes.GetPointsAttr(), t)
        assert pts.shape == (8, 3)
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
    assert struts.GetWidthsInterpolation() == UsdGeom.Tokens.constant  # one width for all: not in every sample
    assert arr(struts.GetWidthsAttr()).shape == (1,) and not struts.GetWidthsAttr().GetTimeSamples()
    times = idx_attr.GetTimeSamples()
    assert len(times) == len(result.log)
    for t in times:
        edges = arr(idx_attr, t)
        e = len(edges)
        assert e > 0 and (edges[:, 0] < edges[:, 1]).all()
        np.testing.assert_array_equal(arr(struts.GetCurveVertexCountsAttr(), t), np.full(e, 2))
        pts, seg = arr(nodes.GetPointsAttr(), t), arr(struts.GetPointsAttr(), t)
        np.testing.assert_array_equal(seg, pts[edges.ravel()])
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


def test_envelope_is_a_guide_with_a_translucent_material(stage):
    """A render shows the lattice, not an opaque box: the envelope is a guide (viewers draw it when guides are on;
    renders and Blender's default import leave it out) and, where shown, translucent."""
    from pxr import UsdShade

    env = stage.GetPrimAtPath("/Lattice/Envelope")
    assert UsdGeom.Imageable(env).GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    material = UsdShade.MaterialBindingAPI(env).ComputeBoundMaterial()[0]
    assert material.GetPath() == "/Lattice/Looks/Envelope"
    surface = material.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    assert surface.GetInput("opacity").Get() == pytest.approx(0.15)


def test_states_are_present_but_invisible(stage):
    states = stage.GetPrimAtPath("/Lattice/States")
    assert UsdGeom.Imageable(states).GetVisibilityAttr().Get() == UsdGeom.Tokens.invisible
    for name in ("before_compression", "after_compression"):
        prim = states.GetChild(name)
        assert prim and UsdGeom.Imageable(prim).ComputeVisibility() == UsdGeom.Tokens.invisible
    for path in ("/Lattice/Nodes", "/Lattice/Struts"):  # the animation is what a viewer draws
        assert UsdGeom.Imageable(stage.GetPrimAtPath(path)).ComputeVisibility() == UsdGeom.Tokens.inherited


@pytest.mark.parametrize("path", ["/Lattice/Nodes", "/Lattice/Struts", "/Lattice/States/after_compression/Struts",
                                  "/Lattice/States/before_compression/Nodes"])
def test_lattice_material_reads_display_color(stage, path):
    """Nodes and struts are bound to a UsdPreviewSurface whose diffuseColor is the displayColor primvar."""
    from pxr import UsdShade

    prim = stage.GetPrimAtPath(path)
    material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    assert material and material.GetPath() == "/Lattice/Looks/Lattice"
    surface = material.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    sources = surface.GetInput("diffuseColor").GetConnectedSources()[0]
    assert len(sources) == 1
    reader = UsdShade.Shader(sources[0].source.GetPrim())
    assert reader.GetIdAttr().Get() == "UsdPrimvarReader_float3"
    assert reader.GetInput("varname").Get() == "displayColor"
    assert UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor").HasValue()


def test_usd_validation_finds_no_error(stage):
    """usd-core's own validators (UsdValidation: schema types, stage metadata, material bindings, shaders...)."""
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    found = [(str(e.GetType()), e.GetName(), e.GetMessage()) for e in errors]
    assert not [f for f in found if f[0].endswith("Error")], found
    assert not found, found  # not even a warning


def test_a_static_lattice_file_validates_too(tmp_path):
    from pxr import UsdValidation

    from warp_lattice.analysis.references import reference_lattice
    from warp_lattice.record.usd import write_lattice_usd

    path = tmp_path / "fcc.usda"
    write_lattice_usd(path, reference_lattice("fcc", 1000.0, per_side=3))
    stage = Usd.Stage.Open(str(path))
    errors = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(
        stage)
    assert not list(errors)
    assert stage.GetPrimAtPath("/Lattice/Struts").HasAPI("MaterialBindingAPI")
