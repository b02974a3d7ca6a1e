"""`warp-lattice analyze`, `reference` and `run --analyze --figures`, end to end, in-process."""

import json

import pytest

from warp_lattice.cli import main


def test_reference_scp27_and_its_analysis(tmp_path, capsys):
    out, analysis, figs = tmp_path / "scp27.json", tmp_path / "scp27-analysis.json", tmp_path / "figs"
    code = main(["reference", "scp", "--side", "1000", "--per-side", "3", "--out", str(out), "--analyze",
                 str(analysis), "--figures", str(figs), "--no-structure"])
    assert code == 0
    lat = json.loads(out.read_text())
    assert len(lat["positions"]) == 27 and len(lat["edges"]) == 54
    a = json.loads(analysis.read_text())
    assert a["topology"]["average_valence"] == pytest.approx(4.0)
    assert a["geometry"]["mean_abs_deviation_pct"] == pytest.approx(0.0, abs=1e-9)
    assert a["rigidity"]["mechanisms"] > 0  # a cube grid of struts is a mechanism
    assert sorted(p.name for p in figs.glob("*.png"))
    assert "27" in capsys.readouterr().out


@pytest.mark.parametrize("kind,nodes", [("fcc", 64), ("hcp", 64)])
def test_reference_by_node_count_is_rigid(tmp_path, kind, nodes):
    analysis = tmp_path / "a.json"
    assert main(["reference", kind, "--nodes", str(nodes), "--analyze", str(analysis), "--no-structure",
                 "--no-truss"]) == 0
    a = json.loads(analysis.read_text())
    assert a["topology"]["nodes"] <= nodes
    assert a["rigidity"]["mechanisms"] == 0


def test_run_then_analyze_each_state_and_formats(tmp_path, capsys):
    usd, report, export = tmp_path / "c8.usda", tmp_path / "c8.json", tmp_path / "c8"
    code = main(["run", "cube", "--nodes", "8", "--seed", "1", "--out", str(usd), "--report", str(report),
                 "--export", str(export), "--every", "5000", "--analyze", "--figures", str(tmp_path / "rf")])
    assert code == 0
    rep = json.loads(report.read_text())
    after = rep["states"]["after_compression"]["analysis"]
    assert after["topology"]["nodes"] == 8 and after["geometry"]["springs"] == 12
    assert after["rigidity"]["mechanisms"] == 6  # the cube frame: 3N-6 = 18, 12 struts
    assert (tmp_path / "rf" / "after_compression_views.png").is_file()
    for state in ("before_compression", "after_compression"):
        out = tmp_path / f"{state}.json"
        assert main(["analyze", str(usd), "--state", state, "--out", str(out), "--no-truss"]) == 0
        a = json.loads(out.read_text())
        assert a["meta"]["state"] == state and a["topology"]["nodes"] == 8
        # the USD holds the envelope: the fill measures, the same as the run's report gave the state
        assert a["fill"]["available"] and a["fill"]["coverage"] == rep["states"][state]["fill"]["coverage"]
        assert a["fill"]["nodes_outside"] == 0 and a["fill"]["top_gap"] <= 0.25
    for source in (export, export / "lattice.json"):  # the export: the cube braced, its 12 struts and 6 more
        out = tmp_path / "x.json"
        assert main(["analyze", str(source), "--out", str(out), "--no-structure", "--no-truss"]) == 0
        got = json.loads(out.read_text())
        assert got["geometry"]["springs"] == 12 + 6 and got["rigidity"]["mechanisms"] == 0
        assert got["fill"] == {"available": False, "reason": "no envelope"}


def test_analyze_unknown_state_is_one_line(tmp_path, capsys):
    usd = tmp_path / "c.usda"
    assert main(["run", "cube", "--nodes", "8", "--max-iterations", "20", "--out", str(usd)]) == 1
    capsys.readouterr()
    assert main(["analyze", str(usd), "--state", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warp-lattice: error:") and "nope" in err[0]
