"""Rhino .3dm: every node and strut read back with rhino3dm, on their layers with their user text and colours; the
model's units; a closed mesh in a .3dm as an envelope, and one line when the file holds none."""

import subprocess
import sys

import numpy as np
import pytest

from warp_lattice.analysis.references import reference_lattice
from warp_lattice.errors import EnvelopeError
from warp_lattice.scene.envelope import load_envelope

rhino3dm = pytest.importorskip("rhino3dm")

from warp_lattice.record.rhino import write_3dm  # noqa: E402


def _objects(model):
    """{layer full path: [(geometry, attributes)]}."""
    paths = {i: model.Layers[i].FullPath for i in range(len(model.Layers))}
    out = {}
    for obj in model.Objects:
        out.setdefault(paths[obj.Attributes.LayerIndex], []).append((obj.Geometry, obj.Attributes))
    return out


def _check_lattice(objects, prefix, lattice):
    points = objects[f"{prefix}Nodes"]
    assert len(points) == lattice.n_nodes
    by_id = {int(a.GetUserString("id")): (g, a) for g, a in points}
    valence = lattice.valence()
    for i, p in enumerate(lattice.positions):
        g, a = by_id[i]
        assert isinstance(g, rhino3dm.Point)
        assert np.allclose([g.Location.X, g.Location.Y, g.Location.Z], p, atol=1e-9 * 1000)
        assert int(a.GetUserString("valence")) == valence[i]
    struts = objects[f"{prefix}Struts"]
    assert len(struts) == lattice.n_edges
    lengths = lattice.lengths()
    mean = lengths.mean()
    found = set()
    for g, a in struts:
        assert isinstance(g, rhino3dm.LineCurve)
        i, j = int(a.GetUserString("node_i")), int(a.GetUserString("node_j"))
        k = int(np.flatnonzero((lattice.edges[:, 0] == i) & (lattice.edges[:, 1] == j))[0])
        found.add(k)
        ends = [[q.X, q.Y, q.Z] for q in (g.PointAtStart, g.PointAtEnd)]
        assert np.allclose(ends, lattice.positions[[i, j]], atol=1e-9 * 1000)
        assert float(a.GetUserString("length")) == pytest.approx(lengths[k], rel=1e-8)
        assert float(a.GetUserString("deviation_pct")) == pytest.approx(100 * (lengths[k] - mean) / mean, abs=1e-4)
        assert a.ColorSource == rhino3dm.ObjectColorSource.ColorFromObject
    assert found == set(range(lattice.n_edges))


def test_every_node_and_strut_reads_back(tmp_path):
    lattice = reference_lattice("fcc", 1000.0, per_side=3)
    rng = np.random.default_rng(1)
    moved = type(lattice)(lattice.positions + rng.normal(scale=10.0, size=lattice.positions.shape), lattice.edges,
                          lattice.envelope)
    path = write_3dm(tmp_path / "lattice.3dm", moved, {"before_compression": lattice}, meters_per_unit=0.001)
    model = rhino3dm.File3dm.Read(str(path))
    assert model.Settings.ModelUnitSystem == rhino3dm.UnitSystem.Millimeters
    objects = _objects(model)
    _check_lattice(objects, "", moved)
    _check_lattice(objects, "States::before_compression::", lattice)
    (mesh, _), = objects["Envelope"]
    assert isinstance(mesh, rhino3dm.Mesh) and mesh.IsClosed and len(mesh.Faces) == len(lattice.envelope.faces)
    colors = {a.ObjectColor for _, a in objects["Struts"]}
    assert len(colors) > 1  # the struts' deviations differ, and so do their colours


def test_a_closed_mesh_in_a_3dm_is_an_envelope_and_an_open_one_is_refused(tmp_path):
    lattice = reference_lattice("scp", 1000.0, per_side=2)
    write_3dm(tmp_path / "box.3dm", lattice)
    env = load_envelope(tmp_path / "box.3dm")
    assert env.volume == pytest.approx(1000.0**3, rel=1e-9)
    model = rhino3dm.File3dm()
    model.Objects.AddLine(rhino3dm.Point3d(0, 0, 0), rhino3dm.Point3d(1, 0, 0))
    open_mesh = rhino3dm.Mesh()
    for p in [(0, 0, 0), (1, 0, 0), (0, 1, 0)]:
        open_mesh.Vertices.Add(*p)
    open_mesh.Faces.AddFace(0, 1, 2)
    model.Objects.AddMesh(open_mesh)
    model.Write(str(tmp_path / "open.3dm"), 8)
    with pytest.raises(EnvelopeError, match=r"holds no closed mesh \(1 open mesh, 1 other object\)"):
        load_envelope(tmp_path / "open.3dm")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "warp_lattice.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_run_writes_3dm_and_a_3dm_envelope_runs(tmp_path):
    done = _cli("run", "cube", "--nodes", "10", "--max-iterations", "2000", "--quiet", "--out", "lattice.3dm",
                "--export", "out", cwd=tmp_path)
    assert done.returncode in (0, 1), done.stderr
    model = rhino3dm.File3dm.Read(str(tmp_path / "lattice.3dm"))
    layers = {model.Layers[i].FullPath for i in range(len(model.Layers))}
    assert {"Nodes", "Struts", "Envelope"} <= layers
    assert len(_objects(model)["Nodes"]) == 10
    assert (tmp_path / "out" / "lattice.3dm").is_file()
    (tmp_path / "scene.toml").write_text('[envelope]\nmesh = "lattice.3dm"\n')
    done = _cli("run", "scene.toml", "--nodes", "8", "--max-iterations", "50", "--quiet", cwd=tmp_path)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    (tmp_path / "empty.toml").write_text('[envelope]\nmesh = "empty.3dm"\n')
    rhino3dm.File3dm().Write(str(tmp_path / "empty.3dm"), 8)
    done = _cli("run", "empty.toml", "--nodes", "8", cwd=tmp_path)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "holds no closed mesh (no mesh, 0 other objects)" in lines[0]
