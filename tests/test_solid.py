"""The solid lattice: one watertight, outward-wound body whose volume is the primitives' union's, every node inside;
its files; the command's checks of the radii."""

import io
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh

from warp_lattice.analysis.references import reference_lattice
from warp_lattice.lattice import Lattice
from warp_lattice.solid import SolidOptions, solidify
from warp_lattice.solid.writers import SUFFIXES, mesh_bytes

pytest.importorskip("manifold3d")


@pytest.fixture(scope="module")
def lattice():
    """An FCC lattice in the 1000-cube, its nodes moved off the symmetric positions (seeded)."""
    ref = reference_lattice("fcc", 1000.0, per_side=3)
    rng = np.random.default_rng(3)
    jitter = rng.normal(scale=15.0, size=ref.positions.shape)
    return Lattice(np.clip(ref.positions + jitter, -499.0, 499.0), ref.edges, ref.envelope)


def union_volume_mc(lattice, r, r2, samples=400_000, seed=0):
    """Monte Carlo volume of the union of the cylinders (r, node to node) and the balls (r2) of ``lattice``, and
    its relative standard error (seeded: the same estimate every time)."""
    rng = np.random.default_rng(seed)
    pad = max(r, r2)
    lo, hi = lattice.positions.min(axis=0) - pad, lattice.positions.max(axis=0) + pad
    pts = rng.uniform(lo, hi, size=(samples, 3))
    inside = np.zeros(samples, dtype=bool)
    a, b = lattice.positions[lattice.edges[:, 0]], lattice.positions[lattice.edges[:, 1]]
    for k in range(len(a)):
        ab = b[k] - a[k]
        t = (pts - a[k]) @ ab / (ab @ ab)
        radial = np.linalg.norm(pts - a[k] - t[:, None] * ab, axis=1)
        inside |= (t >= 0) & (t <= 1) & (radial <= r)
    for q in lattice.positions:
        inside |= np.einsum("ij,ij->i", pts - q, pts - q) <= r2 * r2
    p = float(inside.mean())
    return p * float(np.prod(hi - lo)), float(np.sqrt((1 - p) / (p * samples)))  # (volume, its relative error)


def winding_numbers(vertices, faces, points):
    """The generalised winding number of the closed mesh at each point (1 inside, 0 outside): van Oosterom and
    Strackee's solid angles, an independent inside test."""
    out = []
    tri = vertices[faces]
    for p in points:
        a, b, c = (tri[:, i] - p for i in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la \
            + np.einsum("ij,ij->i", c, a) * lb
        out.append(np.arctan2(num, den).sum() / (2 * np.pi))
    return np.array(out)


def check_valid(solid, bodies=1):
    mesh = trimesh.Trimesh(solid.vertices, solid.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward-wound
    shells = mesh.split(only_watertight=False)  # closed surfaces: a body's outside, or a cavity (inward-wound) in it
    assert solid.bodies == bodies and sum(s.volume > 0 for s in shells) == bodies
    assert mesh.volume == pytest.approx(solid.volume, rel=1e-6)
    return mesh


@pytest.mark.parametrize("method,node_factor", [("boolean", 1.0), ("boolean", 1.6), ("sdf", 1.0), ("sdf", 1.6)])
def test_solid_is_one_watertight_body_of_the_union_s_volume(lattice, method, node_factor):
    r = 0.08 * float(lattice.lengths().mean())
    r2 = node_factor * r
    solid = solidify(lattice, SolidOptions(strut_radius=r, node_radius=r2, method=method, voxel=r / 3))
    check_valid(solid)
    assert solid.method == method
    expected, rel_se = union_volume_mc(lattice, r, r2)
    assert rel_se < 0.005  # the estimate's own standard error, well inside the 2 % asked of the solid
    assert solid.volume == pytest.approx(expected, rel=0.02)
    assert np.all(winding_numbers(solid.vertices, solid.faces, lattice.positions) > 0.5)
    if node_factor == 1.0:  # no strut crosses another: the tubes of a connected graph have its cycle rank as genus
        assert solid.genus == lattice.n_edges - lattice.n_nodes + 1


@pytest.mark.parametrize("method", ["boolean", "sdf"])
def test_struts_so_thick_that_they_merge_still_make_one_solid(lattice, method):
    r = 0.6 * float(lattice.lengths().mean())
    solid = solidify(lattice, SolidOptions(strut_radius=r, method=method, voxel=r / 3))
    check_valid(solid)
    assert solid.genus < lattice.n_edges - lattice.n_nodes + 1  # the merged struts closed loops
    assert np.all(winding_numbers(solid.vertices, solid.faces, lattice.positions) > 0.5)


@pytest.mark.parametrize("method", ["boolean", "sdf"])
def test_clip_and_skin_stay_in_the_envelope_and_join_the_lattice(lattice, method):
    r = 0.06 * float(lattice.lengths().mean())
    clipped = solidify(lattice, SolidOptions(strut_radius=r, clip=True, method=method, voxel=r / 3))
    check_valid(clipped)
    lo, hi = lattice.envelope.bounds
    assert np.all(clipped.vertices >= lo - 1e-6 * 1000) and np.all(clipped.vertices <= hi + 1e-6 * 1000)
    whole = solidify(lattice, SolidOptions(strut_radius=r, method=method, voxel=r / 3))
    assert clipped.volume < whole.volume
    shell = 25.0
    skinned = solidify(lattice, SolidOptions(strut_radius=r, shell=shell, method=method, voxel=shell / 3))
    check_valid(skinned)
    assert np.all(skinned.vertices >= lo - 1e-3) and np.all(skinned.vertices <= hi + 1e-3)
    skin = 1000.0**3 - (1000.0 - 2 * shell) ** 3
    assert 0.99 * skin < skinned.volume < 1.01 * (skin + clipped.volume)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_each_format_reads_back_as_the_same_closed_mesh(lattice, suffix):
    solid = solidify(lattice, SolidOptions(strut_radius=30.0, method="boolean", segments=8))
    data = mesh_bytes(solid.vertices, solid.faces, suffix)
    if suffix == ".3mf":
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            assert {"[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"} <= set(z.namelist())
            model = ET.fromstring(z.read("3D/3dmodel.model"))
        ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
        assert model.get("unit") == "millimeter"
        v = np.array([[float(e.get(k)) for k in "xyz"] for e in model.iterfind(".//m:vertex", ns)])
        f = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")] for e in model.iterfind(".//m:triangle", ns)])
        mesh = trimesh.Trimesh(v, f, process=False)
    else:
        mesh = trimesh.load(trimesh.util.wrap_as_stream(data), file_type=suffix[1:], force="mesh")
        mesh.merge_vertices()
    assert len(mesh.faces) == len(solid.faces)
    assert mesh.is_watertight and mesh.volume == pytest.approx(solid.volume, rel=1e-5)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "warp_lattice.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def lattice_json(tmp_path_factory, lattice):
    path = tmp_path_factory.mktemp("solid") / "lattice.json"
    path.write_text(json.dumps({"positions": lattice.positions.tolist(), "edges": lattice.edges.tolist()}))
    return path


@pytest.mark.parametrize("flags,words", [
    (["--strut-radius", "0"], "--strut-radius = 0 must be a positive length"),
    (["--strut-radius", "-3"], "--strut-radius = -3 must be a positive length"),
    (["--strut-radius", "nan"], "--strut-radius = nan must be a positive length"),
    (["--strut-radius", "1e6"], "--strut-radius = 1e+06 is larger than the lattice"),
    (["--strut-radius", "10", "--node-radius", "inf"], "--node-radius = inf must be a positive length"),
    (["--strut-radius", "10", "--shell", "5"], "--shell needs the envelope"),
    (["--strut-radius", "10", "--shell", "600", "--envelope", "cube"], "--shell = 600 is larger than the lattice"),
    (["--strut-radius", "10", "--segments", "2"], "--segments 2 must be a whole number of at least 3"),
])
def test_bad_dimensions_are_one_line_and_exit_2(lattice_json, tmp_path, flags, words):
    out = tmp_path / "part.stl"
    done = _cli("solidify", str(lattice_json), "--out", str(out), *flags, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warp-lattice: error: ") and words in lines[0], done.stderr
    assert not out.exists()


def test_solidify_writes_a_printable_stl(lattice_json, tmp_path):
    out = tmp_path / "part.stl"
    done = _cli("solidify", str(lattice_json), "--strut-radius", "25", "--shell", "20", "--envelope", "cube",
                "--out", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    mesh = trimesh.load(out, force="mesh")
    mesh.merge_vertices()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert sum(s.volume > 0 for s in mesh.split(only_watertight=False)) == 1  # the skin's cavity holds the lattice
    assert "bodies     1" in done.stdout


def test_run_writes_the_final_lattice_as_a_solid(tmp_path):
    out = tmp_path / "part.3mf"
    done = _cli("run", "cube", "--nodes", "12", "--max-iterations", "3000", "--quiet", "--solid", str(out),
                "--strut-radius", "40", cwd=tmp_path)
    assert done.returncode in (0, 1), done.stderr
    with zipfile.ZipFile(out) as z:
        model = ET.fromstring(z.read("3D/3dmodel.model"))
    assert len(list(model.iter("{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}triangle"))) > 100
    assert "solid" in done.stdout


def test_run_checks_the_solid_s_flags_before_the_run(tmp_path):
    done = _cli("run", "cube", "--nodes", "12", "--solid", str(tmp_path / "p.stl"), "--strut-radius", "5000",
                cwd=tmp_path)
    assert done.returncode == 2 and "is larger than the lattice" in done.stderr
    done = _cli("run", "cube", "--nodes", "12", "--strut-radius", "5", cwd=tmp_path)
    assert done.returncode == 2 and "give --solid FILE too" in done.stderr
