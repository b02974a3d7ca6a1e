"""The smaller defects a new user met (issue 14): a run that writes nothing says so, the reference's deviation shows
no float noise, the forces figure names its load case and unit, and a non-manifold edge is not called a hole."""

import numpy as np
import pytest
import trimesh

from warp_lattice.cli import main


def test_a_run_without_outputs_says_it_writes_nothing(tmp_path, capsys):
    assert main(["run", "cube", "--nodes", "8", "--max-iterations", "10"]) == 1
    err = capsys.readouterr().err
    assert "warp-lattice: note: no --out, --report or --export: this run writes no file" in err
    main(["run", "cube", "--nodes", "8", "--max-iterations", "10", "--report", str(tmp_path / "r.json")])
    main(["run", "cube", "--nodes", "8", "--max-iterations", "10", "--quiet"])
    assert "note:" not in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["fcc", "hcp", "scp"])
def test_reference_deviation_has_no_float_noise(kind, capsys):
    assert main(["reference", kind, "--per-side", "3"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("deviation"))
    assert row.split()[1] == "0%" and "e-" not in row


def test_analysis_table_rounds_float_noise_to_zero():
    from warp_lattice.analysis.summary import summary_table_rows

    geometry = {"nodes": 18, "springs": 51, "mean_length": 500.0, "min_length": 500.0, "max_length": 500.0,
                "mean_abs_deviation": 3.232e-14, "mean_abs_deviation_pct": 6.46e-15,
                "nearest_neighbour": {"mean": 500.0, "min": 500.0}}
    row = dict(summary_table_rows({"geometry": geometry}))["length deviation"]
    assert row.startswith("0 (0%") and "e-" not in row
    geometry.update(mean_abs_deviation=21.9, mean_abs_deviation_pct=4.38)
    assert dict(summary_table_rows({"geometry": geometry}))["length deviation"] == "21.9 (4.38%)"


def test_a_top_gap_that_rounds_to_zero_shows_no_sign():
    from warp_lattice.analysis.summary import summary_table_rows

    fill = {"available": True, "coverage": 0.999, "void": 0.64, "top_gap": -0.001, "nodes_outside": 0,
            "struts_outside": 0, "strut_exit": 0.0}
    row = dict(summary_table_rows({"fill": fill}))["fill (s = mean strut)"]
    assert "top gap 0.00 s" in row and "-0.00" not in row
    fill["top_gap"] = -0.02
    assert "top gap -0.02 s" in dict(summary_table_rows({"fill": fill}))["fill (s = mean strut)"]


def test_forces_figure_names_the_load_case_and_unit(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from warp_lattice.figures import write_figures
    from warp_lattice.lattice import Lattice

    saved = []
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: saved.append((str(path), self)))
    lattice = Lattice(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]),
                      np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], np.int32))
    write_figures(lattice, tmp_path, axial_forces=np.array([-2.0, 1.5, 0.0, 3.0, -1.0, 0.5]),
                  load_case="self-weight (steel tube struts, floor nodes pinned)", force_unit="N")
    fig = next(f for path, f in saved if path.endswith("forces.png"))
    assert "axial forces under self-weight (steel tube struts, floor nodes pinned), in N" in fig._suptitle.get_text()
    labels = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert any(label.endswith("max 2 N)") and label.startswith("compression") for label in labels), labels
    assert any(label.endswith("max 3 N)") and label.startswith("tension") for label in labels), labels


def test_the_cli_forces_figure_is_self_weight_in_newtons(tmp_path, monkeypatch):
    pytest.importorskip("scipy")
    seen = {}
    import warp_lattice.figures as figures

    real = figures.write_figures

    def spy(*args, **kwargs):
        seen.update(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(figures, "write_figures", spy)
    assert main(["reference", "fcc", "--per-side", "2", "--figures", str(tmp_path), "--no-structure",
                 "--no-rigidity"]) == 0
    assert seen["force_unit"] == "N" and seen["load_case"].startswith("self-weight")
    assert (tmp_path / "forces.png").is_file()


def _two_cubes_meeting_at_an_edge(path):
    a = trimesh.creation.box(extents=(1000.0, 1000.0, 1000.0))
    b = a.copy()
    b.apply_translation((1000.0, 1000.0, 0.0))  # shares the vertical edge x = y = 500 with a
    trimesh.util.concatenate([a, b]).export(path)


@pytest.mark.parametrize("repair", [False, True], ids=["plain", "repair"])
def test_a_non_manifold_edge_is_not_called_a_hole(tmp_path, capsys, repair):
    _two_cubes_meeting_at_an_edge(tmp_path / "two.obj")
    (tmp_path / "scene.toml").write_text('[envelope]\nmesh = "two.obj"\n')
    code = main(["run", str(tmp_path / "scene.toml"), "--nodes", "8"] + (["--repair"] if repair else []))
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and "not watertight" in err, err
    assert "1 edge shared by more than two faces (non-manifold)" in err
    assert "hole" not in err and "open edge" not in err
    assert "delete the extra faces, or separate the solids" in err
    assert ("--repair does not change them" in err) is not repair


def test_open_edges_still_suggest_repair(tmp_path, capsys):
    box = trimesh.creation.box(extents=(1000.0, 1000.0, 1000.0))
    trimesh.Trimesh(box.vertices, box.faces[1:], process=False).export(tmp_path / "open.obj")
    (tmp_path / "scene.toml").write_text('[envelope]\nmesh = "open.obj"\n')
    assert main(["run", str(tmp_path / "scene.toml"), "--nodes", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "3 open edges (holes) (try --repair)" in err
