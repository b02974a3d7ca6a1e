"""Mesh validation, case by case: each defect gives one error line (exit 2) or a warning and a run."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from warp_lattice.cli import main
from warp_lattice.errors import EnvelopeError
from warp_lattice.scene.envelope import load_envelope, validated_envelope
from warp_lattice.scene.mesh_checks import (
    degenerate_faces,
    duplicate_faces,
    merge_vertices,
    misoriented_shells,
    shell_labels,
    winding_numbers,
)
from warp_lattice.scene.selfintersect import self_intersections, triangles_cross

BOX = trimesh.creation.box(extents=(100.0, 100.0, 100.0))


def write_obj(path: Path, vertices, faces) -> Path:
    path.write_text("".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in np.asarray(vertices, float))
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    return path


def scene_for(tmp_path: Path, vertices, faces, name="mesh.obj") -> Path:
    write_obj(tmp_path / name, vertices, faces)
    path = tmp_path / "scene.toml"
    path.write_text(f'[envelope]\nmesh = "{name}"\n')
    return path


def run(capsys, scene, *extra) -> tuple[int, list[str], str]:
    code = main(["run", str(scene), "--nodes", "6", "--max-iterations", "20", "--quiet", *map(str, extra)])
    out, err = capsys.readouterr()
    return code, err.splitlines(), out


def one_error(capsys, scene, *extra) -> str:
    code, err, _ = run(capsys, scene, *extra)
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("warp-lattice: error: "), err
    return err[0].removeprefix("warp-lattice: error: ")


def warnings_of(err: list[str]) -> list[str]:
    return [line.removeprefix("warp-lattice: warning: ") for line in err if line.startswith("warp-lattice: warning: ")]


def two_boxes(offset, invert_second=False):
    other = BOX.copy()
    other.apply_translation(offset)
    if invert_second:
        other.invert()
    return trimesh.util.concatenate([BOX, other])


# --- errors --------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_vertex(tmp_path, capsys, value):
    v = BOX.vertices.copy()
    v[3, 1] = float(value)
    msg = one_error(capsys, scene_for(tmp_path, v, BOX.faces))
    assert "mesh.obj" in msg and "1 vertex with non-finite coordinates" in msg and "vertex 3" in msg


def test_unused_non_finite_vertex_is_harmless(tmp_path, capsys):
    code, err, _ = run(capsys, scene_for(tmp_path, np.vstack([BOX.vertices, [[np.nan, 0, 0]]]), BOX.faces))
    assert code == 1 and not [line for line in err if "error" in line], err


def test_duplicate_face(tmp_path, capsys):
    msg = one_error(capsys, scene_for(tmp_path, BOX.vertices, np.vstack([BOX.faces, BOX.faces[4:6]])))
    assert "2 duplicate faces" in msg and "try --repair" in msg


def test_degenerate_face(tmp_path, capsys):
    msg = one_error(capsys, scene_for(tmp_path, BOX.vertices, np.vstack([BOX.faces, [[0, 0, 1]]])))
    assert "1 degenerate face" in msg and "try --repair" in msg


def test_sliver_is_degenerate():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-9, 0], [0, 1, 0]], float)
    assert degenerate_faces(v, np.array([[0, 1, 2], [0, 1, 3]])).tolist() == [True, False]
    assert duplicate_faces(np.array([[0, 1, 2], [2, 1, 0], [1, 2, 3]])).tolist() == [False, True, False]


def test_mesh_far_from_the_origin(tmp_path, capsys):
    msg = one_error(capsys, scene_for(tmp_path, BOX.vertices + 1e9, BOX.faces))
    assert "too far from the origin" in msg and "float32" in msg


@pytest.mark.parametrize("factor,expect", [(1e-13, "L = 1e-11"), (1e8, "reaches 5e+09 from the origin")])
def test_scale_outside_the_float32_range(tmp_path, capsys, factor, expect):
    msg = one_error(capsys, scene_for(tmp_path, BOX.vertices * factor, BOX.faces))
    assert expect in msg and "rescale" in msg


@pytest.mark.parametrize("factor", [1e-9, 1e6])
def test_tiny_and_huge_meshes_run(tmp_path, capsys, factor):
    """trimesh's own vertex merge (absolute 1e-8) would collapse the tiny one; ours is relative."""
    code, err, out = run(capsys, scene_for(tmp_path, BOX.vertices * factor, BOX.faces))
    assert code == 1 and not err, err


def test_not_watertight_even_after_repair(tmp_path, capsys):
    """A hexagonal hole (the faces around a vertex of valence 6): trimesh fills only holes of 3 or 4 edges."""
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=50.0)
    valence = np.bincount(sphere.faces.ravel())
    around = (sphere.faces == np.flatnonzero(valence == 6)[0]).any(axis=1)
    code, err, _ = run(capsys, scene_for(tmp_path, sphere.vertices, sphere.faces[~around]), "--repair")
    assert code == 2 and len(err) == 2, err
    assert "--repair: could not fill the holes (6 open edges" in warnings_of(err)[0]
    assert err[1].startswith("warp-lattice: error: ") and "not watertight even after --repair: 6 open edges" in err[1]
    assert "more than 4 edges" in err[1]


# --- repair --------------------------------------------------------------------------------------------------------


def test_repair_fills_a_hole_and_says_so(tmp_path, capsys):
    code, err, out = run(capsys, scene_for(tmp_path, BOX.vertices, BOX.faces[:-1]), "--repair")
    assert code == 1
    (w,) = warnings_of(err)
    assert "--repair" in w and "filled holes with 1 face (open edges 3 -> 0)" in w


def test_repair_removes_duplicate_and_degenerate_faces(tmp_path, capsys):
    faces = np.vstack([BOX.faces, BOX.faces[:1], [[0, 0, 1]]])
    code, err, _ = run(capsys, scene_for(tmp_path, BOX.vertices, faces), "--repair")
    assert code == 1
    (w,) = warnings_of(err)
    assert "removed 1 degenerate face" in w and "removed 1 duplicate face" in w


def test_repair_merges_a_triangle_soup(tmp_path, capsys):
    soup = BOX.vertices[BOX.faces].reshape(-1, 3)
    env = load_envelope(write_obj(tmp_path / "soup.obj", soup, np.arange(len(soup)).reshape(-1, 3)))
    assert len(env.vertices) == 8  # vertices are merged on load, repair or not
    code, err, _ = run(capsys, scene_for(tmp_path, BOX.vertices, BOX.faces), "--repair")
    assert code == 1 and warnings_of(err) == [f"envelope mesh {str(tmp_path / 'mesh.obj')!r} --repair: nothing "
                                              "needed repair"]


def test_repair_fixes_inconsistent_winding(tmp_path, capsys):
    faces = BOX.faces.copy()
    faces[0] = faces[0][::-1]
    assert "inconsistent face winding" in one_error(capsys, scene_for(tmp_path, BOX.vertices, faces))
    code, err, _ = run(capsys, tmp_path / "scene.toml", "--repair")
    assert code == 1 and "re-wound" in warnings_of(err)[0]


# --- shells --------------------------------------------------------------------------------------------------------


def test_disconnected_shells_are_filled_together(tmp_path, capsys):
    m = two_boxes((300, 0, 0))
    report = tmp_path / "r.json"
    code, err, _ = run(capsys, scene_for(tmp_path, m.vertices, m.faces), "--report", report)
    assert code == 1
    (w,) = warnings_of(err)
    assert "2 disconnected shells" in w and "filled together as one volume" in w and "no node count per shell" in w
    assert json.loads(report.read_text())["envelope"]["volume"] == pytest.approx(2e6)


def test_a_shell_wound_inside_out_is_flipped(tmp_path, capsys):
    m = two_boxes((300, 0, 0), invert_second=True)
    report = tmp_path / "r.json"
    code, err, _ = run(capsys, scene_for(tmp_path, m.vertices, m.faces), "--report", report)
    assert code == 1
    assert any("1 of 2 shells were wound against their nesting" in w for w in warnings_of(err)), err
    assert json.loads(report.read_text())["envelope"]["volume"] == pytest.approx(2e6)


def test_a_cavity_is_kept():
    inner = trimesh.creation.box(extents=(40.0, 40.0, 40.0))
    inner.invert()
    m = trimesh.util.concatenate([BOX, inner])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = validated_envelope(m, "hollow")
    assert env.volume == pytest.approx(1e6 - 64e3)
    assert any("1 of them cavities" in str(w.message) for w in caught)
    labels, count = shell_labels(m.faces, len(m.vertices))
    assert count == 2 and not misoriented_shells(m.vertices, m.faces, labels, count).any()


def test_shells_that_cancel_enclose_no_volume():
    """Two overlapping copies of a torus, the first read as a cavity of the second: no net volume, one line."""
    ring = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=16, minor_sections=8)
    v, f = np.asarray(ring.vertices, float), np.asarray(ring.faces)
    v = np.vstack([v, v + np.ptp(v, axis=0) * 0.37]) * 1000.0
    m = trimesh.Trimesh(v, np.vstack([f, f + len(ring.vertices)]), process=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(EnvelopeError, match="encloses no net volume"):
            validated_envelope(m, "rings")


def test_winding_numbers():
    w = winding_numbers([[0, 0, 0], [70, 0, 0], [49, 49, 49]], BOX.vertices, BOX.faces, block=7)
    assert w == pytest.approx([1.0, 0.0, 1.0], abs=1e-9)


# --- self-intersections --------------------------------------------------------------------------------------------


def test_overlapping_shells_intersect(tmp_path, capsys):
    m = two_boxes((30, 40, 35))
    code, err, _ = run(capsys, scene_for(tmp_path, m.vertices, m.faces))
    assert code == 1
    w = [w for w in warnings_of(err) if "intersects itself" in w]
    assert w and "pairs of faces cross" in w[0]


def test_a_vertex_pushed_through_the_opposite_face():
    v = BOX.vertices.copy()
    corner = np.argmax(v.sum(axis=1))
    v[corner] = -1.5 * v[corner]
    found = self_intersections(v, BOX.faces)
    assert found.crossing_pairs > 0 and not found.capped


def test_clean_meshes_do_not_intersect():
    for mesh in (BOX, trimesh.creation.icosphere(3), trimesh.creation.torus(3.0, 1.0), trimesh.creation.capsule()):
        assert self_intersections(mesh.vertices, mesh.faces).crossing_pairs == 0


def test_touching_and_crossing_triangles():
    t = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    through = np.array([[[0.2, 0.2, -1], [0.2, 0.2, 1], [0.3, 0.9, 0.5]]], float)
    resting = np.array([[[0.2, 0.2, 0], [0.2, 0.2, 1], [0.3, 0.9, 1]]], float)  # a vertex on the face
    apart = through + [0, 0, 5]
    assert triangles_cross(t, through).tolist() == [True]
    assert triangles_cross(t, resting).tolist() == [False]
    assert triangles_cross(t, apart).tolist() == [False]


def test_big_meshes_are_sampled():
    sphere = trimesh.creation.icosphere(5)
    found = self_intersections(sphere.vertices, sphere.faces, max_faces=2000)
    assert found.capped and found.faces_checked == 2000 and found.faces == len(sphere.faces)


def test_relative_vertex_merge_keeps_tiny_meshes():
    tiny = trimesh.Trimesh(BOX.vertices[BOX.faces].reshape(-1, 3) * 1e-10, np.arange(36).reshape(-1, 3),
                           process=False)
    merged = merge_vertices(tiny)
    assert len(merged.vertices) == 8 and merged.is_watertight


def test_errors_name_the_file(tmp_path):
    with pytest.raises(EnvelopeError, match="mesh.obj"):
        load_envelope(write_obj(tmp_path / "mesh.obj", BOX.vertices, BOX.faces[:-2]))
