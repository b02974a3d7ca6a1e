"""The command line, in-process: a full run with every output, the scene list, a run that does not finish,
and reproducibility from the seed."""

import contextlib
import io
import json

import numpy as np
import pytest

from warp_lattice.cli import main
from warp_lattice.record.export import read_csv

STATE_KEYS = ("l0", "springs", "laman", "mean_length", "mean_abs_deviation", "mean_abs_deviation_pct",
              "average_valence", "valence_histogram")


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    out, report, export = folder / "cube8.usdc", folder / "report.json", folder / "export"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):  # capsys is function-scoped
        code = main(["run", "cube", "--nodes", "8", "--seed", "1", "--out", str(out), "--report", str(report),
                     "--export", str(export), "--every", "5000"])
    return code, stdout.getvalue(), out, json.loads(report.read_text()), export


def test_exit_code_and_summary(full_run):
    code, stdout, out, _, export = full_run
    assert code == 0
    rows = dict(line.split(None, 1) for line in stdout.splitlines() if line.strip() and "compression " not in line)
    assert rows["scene"].strip() == "cube" and rows["nodes"].strip() == "8" and rows["seed"].strip() == "1"
    assert rows["converged"].strip() == "true" and rows["compressions"].strip() == "3"
    assert "before compression" in stdout and "after compression" in stdout
    assert str(out) in stdout and str(export) in stdout


def test_report_fields(full_run):
    r = full_run[3]
    assert (r["scene"], r["nodes"], r["seed"], r["device"]) == ("cube", 8, 1, "cpu")
    assert r["converged"] is True and r["compressions"] == 3 and r["phase"] == "done"
    assert 20_000 < r["iterations"] < 100_000
    for name in ("before_compression", "after_compression"):
        s = r["states"][name]
        assert all(k in s for k in STATE_KEYS), name
        assert s["springs"] == 12 and s["laman"] == 18 and s["average_valence"] == 3.0
        assert s["valence_histogram"] == [0, 0, 0, 8]
        assert s["mean_length"] == pytest.approx(1000.0, abs=4.0) and s["l0"] == pytest.approx(1000.0, rel=0.01)
        assert s["mean_abs_deviation_pct"] == pytest.approx(100 * s["mean_abs_deviation"] / s["mean_length"])
    assert r["states"]["before_compression"]["iteration"] < r["states"]["after_compression"]["iteration"]
    assert r["states"]["after_compression"]["iteration"] == r["iterations"]


def test_report_log_rows(full_run):
    r = full_run[3]
    its = [row["iteration"] for row in r["log"]]
    assert its == [*range(5000, r["iterations"] + 1, 5000), r["iterations"]]
    assert all(k in row for row in r["log"] for k in ("phase", "l0", "springs", "mean_length", "valence_histogram"))
    assert r["log"][-1]["springs"] == r["final"]["springs"] == 12


def test_export_matches_the_final_state(full_run):
    _, _, out, r, export = full_run
    for name in ("nodes.csv", "edges.csv", "lattice.json", "lattice.obj"):
        assert (export / name).is_file()
    lat = read_csv(export)  # the final lattice and its bracing struts: the rigid frame the run ends with
    final, braced = r["final"], r["bracing"]["lattice"]
    assert lat.n_nodes == 8 and lat.n_edges == final["springs"] + r["bracing"]["added"] == braced["springs"]
    assert r["bracing"]["rigid"] and lat.edges[final["springs"]:].tolist() == r["bracing"]["struts"]
    assert np.bincount(lat.valence()).tolist() == braced["valence_histogram"]
    assert lat.lengths().mean() == pytest.approx(braced["mean_length"], rel=1e-6)
    nodes = np.loadtxt(export / "nodes.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(nodes[:, 0], np.arange(8))
    np.testing.assert_array_equal(nodes[:, 4], lat.valence())
    edges = np.loadtxt(export / "edges.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(edges[:, 2], lat.lengths(), rtol=1e-6)
    # the same lattice as the USD file's last time sample
    from pxr import Usd

    stage = Usd.Stage.Open(str(out))
    end = stage.GetEndTimeCode()
    pts = np.asarray(stage.GetPrimAtPath("/Lattice/Nodes").GetAttribute("points").Get(end))
    idx = np.asarray(stage.GetPrimAtPath("/Lattice/Struts").GetAttribute("warp_lattice:nodeIndices").Get(end))
    np.testing.assert_allclose(lat.positions, pts, rtol=1e-6)
    np.testing.assert_array_equal(lat.edges[:final["springs"]], idx)  # the last sample: as the method made it
    braced_idx = stage.GetPrimAtPath("/Lattice/States/braced/Struts").GetAttribute("warp_lattice:nodeIndices").Get()
    np.testing.assert_array_equal(lat.edges, np.asarray(braced_idx))
    js = json.loads((export / "lattice.json").read_text())
    np.testing.assert_allclose(js["positions"], lat.positions, rtol=1e-6)
    assert js["edges"] == lat.edges.tolist()


def test_scenes_lists_the_builtin_scenes(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["scene", "envelope", "nodes"]
    assert sorted(line.split()[0] for line in out[1:]) == ["arch", "capsule", "cavity", "cone", "cube", "dumbbell",
                                                           "ellipsoid", "lprism", "slab", "sphere", "tetrahedron",
                                                           "torus"]


def test_unfinished_run_exits_1_with_its_phase(tmp_path, capsys):
    report = tmp_path / "r.json"
    code = main(["run", "cube", "--nodes", "8", "--max-iterations", "100", "--report", str(report), "--quiet"])
    assert code == 1
    r = json.loads(report.read_text())
    assert r["converged"] is False and r["phase"] == "grow" and r["iterations"] == 100
    assert r["states"] == {} and r["log"][-1]["iteration"] == 100
    assert "false (in grow: stopped at the guard of 100 iterations" in capsys.readouterr().out


def run_export(folder, seed, capsys):
    code = main(["run", "cube", "--nodes", "27", "--seed", str(seed), "--max-iterations", "2500", "--every", "500",
                 "--export", str(folder), "--quiet"])
    capsys.readouterr()
    assert code == 1
    return read_csv(folder)


def test_same_seed_same_lattice_on_cpu(tmp_path, capsys):
    a, b = run_export(tmp_path / "a", 1, capsys), run_export(tmp_path / "b", 1, capsys)
    c = run_export(tmp_path / "c", 2, capsys)
    assert a.n_edges > 10  # struts exist, so the comparison covers them
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.edges, b.edges)
    assert (tmp_path / "a" / "nodes.csv").read_bytes() == (tmp_path / "b" / "nodes.csv").read_bytes()
    assert not np.allclose(a.positions, c.positions)


def test_a_missing_optional_dependency_is_one_line_before_the_run(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    code = main(["run", "cube", "--nodes", "10", "--figures", str(tmp_path / "figs"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--figures needs matplotlib" in err and "pip install -e '.[analysis]'" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "figs").exists()


def test_run_sets_any_parameter(tmp_path, capsys):
    """--set SECTION.KEY=VALUE reaches the run (the report's parameters); a misspelt one is one line, exit 2."""
    report = tmp_path / "r.json"
    code = main(["run", "cube", "--nodes", "8", "--max-iterations", "300", "--set", "controller.pace=spacing",
                 "--set", "simulation.damping=0.99", "--set", "simulation.nodes=20", "--report", str(report)])
    assert code == 1  # not converged in 300 iterations
    params = json.loads(report.read_text())["parameters"]
    assert params["controller"]["pace"] == "spacing" and params["simulation"]["damping"] == 0.99
    assert params["simulation"]["nodes"] == 8  # the named flag wins
    capsys.readouterr()
    assert main(["run", "cube", "--set", "controler.pace=spacing"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean 'controller'" in err[0]


def test_a_preset_sets_its_values_below_set(tmp_path, capsys):
    """--preset fast reaches the run's parameters, --set overrides a value of it, a preset TOML file works the same,
    and an unknown name or a bad value in a file is one line, exit 2."""
    from warp_lattice.scene.presets import PRESETS

    report = tmp_path / "r.json"
    code = main(["run", "cube", "--nodes", "8", "--max-iterations", "200", "--preset", "fast",
                 "--set", "controller.still_fraction=0.2", "--report", str(report)])
    assert code == 1
    controller = json.loads(report.read_text())["parameters"]["controller"]
    for key, value in PRESETS["fast"]["controller"].items():
        assert controller[key] == (0.2 if key == "still_fraction" else value), key
    preset = tmp_path / "mine.toml"
    preset.write_text("[controller]\npace = \"spacing\"\nspacing_pad_stroke = 700\n")
    code = main(["run", "cube", "--nodes", "8", "--max-iterations", "200", "--preset", str(preset),
                 "--report", str(report)])
    controller = json.loads(report.read_text())["parameters"]["controller"]
    assert controller["pace"] == "spacing" and controller["spacing_pad_stroke"] == 700
    assert controller["still_fraction"] == 0.0  # the default: not in the file
    capsys.readouterr()
    for bad, words in (("quick", "unknown preset 'quick'"), (str(tmp_path / "none.toml"), "does not exist")):
        assert main(["run", "cube", "--nodes", "8", "--preset", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert json.loads(report.read_text())["preset"] == str(preset)
    bad_files = {"[controller]\nspacing_pad_stroke = -3\n": "spacing_pad_stroke",
                 "[controller]\npase = \"spacing\"\n": "controller.pase",
                 "pace = \"spacing\"\n": "'pace' is not a section",
                 "[envelope]\nmesh = \"torus.stl\"\n": "belongs to a scene file"}
    for text, words in bad_files.items():
        preset.write_text(text)
        assert main(["run", "cube", "--nodes", "8", "--preset", str(preset)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0] and str(preset) in err[0], err
    for bad, words in (("fats", "did you mean 'fast'"), ("", "--preset is empty"), (str(tmp_path), "is a folder")):
        assert main(["run", "cube", "--nodes", "8", "--preset", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    preset.write_text("name = \"mine\"\ndescription = \"a slow pad\"\n[controller]\nspacing_pad_step = 5e-3\n")
    assert main(["run", "cube", "--nodes", "8", "--max-iterations", "50", "--preset", str(preset),
                 "--report", str(report)]) == 1
    assert json.loads(report.read_text())["parameters"]["controller"]["spacing_pad_step"] == 5e-3


def test_a_preset_is_over_the_scene_file(tmp_path):
    """The order: the scene file, the preset over it, --set over both."""
    scene = tmp_path / "mine.toml"
    scene.write_text("[envelope]\nprimitive = \"box\"\n[controller]\npace = \"spacing\"\nstill_fraction = 0.2\n"
                     "l0_step = 2e-4\n")
    report = tmp_path / "r.json"
    assert main(["run", str(scene), "--nodes", "8", "--max-iterations", "50", "--preset", "thesis",
                 "--set", "controller.still_fraction=0.05", "--report", str(report)]) == 1
    controller = json.loads(report.read_text())["parameters"]["controller"]
    assert controller["pace"] == "thesis" and controller["still_fraction"] == 0.05
    assert controller["l0_step"] == 2e-4  # not in the preset: the scene's


def test_the_thesis_preset_is_the_defaults():
    """--preset thesis names the defaults: a scene with it has the same parameters as one without."""
    from warp_lattice import load_scene
    from warp_lattice.scene.presets import preset_values

    scene = load_scene("cube")
    assert scene.replace(**preset_values("thesis")).params == scene.params
