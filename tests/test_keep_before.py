"""Failure mode 10 (``fill.keep_before``): a run whose compressions leave a lattice that fails the fill thresholds,
where the lattice before them passed, ends with the lattice before them.

The case: the cube, 14 nodes, seed 3, c_D = 1.05. The growth ends as the face-centred cubic cell (8 corners and 6
face centres, every strut 707.1, interior void 0.62 s). The compressions push the lattice into a hollow cage: every
node on an edge of the cube, l0 952.4 (where D = 1.05 l0 reaches the cube's side), interior void 0.853 s against the
gate's 0.85 s."""

import json

import numpy as np
import pytest

from warp_lattice.analysis.fill import fill_verdict
from warp_lattice.analysis.readers import read_lattice
from warp_lattice.cli import main
from warp_lattice.engine.checkpoint import read_checkpoint
from warp_lattice.engine.result import CheckpointPolicy
from warp_lattice.engine.resume_checks import check_resumable
from warp_lattice.engine.simulate import simulate
from warp_lattice.experiment.report import _fill_lines
from warp_lattice.record.export import read_csv
from warp_lattice.scene.registry import load_scene


def strut_lengths(lattice) -> np.ndarray:
    return np.linalg.norm(lattice.positions[lattice.edges[:, 0]] - lattice.positions[lattice.edges[:, 1]], axis=1)


def hollowed(**fill):
    return load_scene("cube").replace(simulation={"nodes": 14, "seed": 3, "c_D": 1.05}, fill=fill)


def test_a_compression_that_hollows_the_lattice_ends_with_the_lattice_before_it(device):
    scene = hollowed()
    r = simulate(scene, device)
    before, after = r.states["before_compression"], r.states["after_compression"]
    assert r.converged and not r.unfilled and not fill_verdict(r.fill["final"], scene.params.fill)
    if r.kept is None:  # another device's arithmetic may leave a lattice that fills: then nothing is kept
        assert not fill_verdict(r.fill["after_compression"], scene.params.fill)
        return
    assert r.kept["state"] == "before_compression" and r.kept["why"] == fill_verdict(
        r.fill["after_compression"], scene.params.fill)
    assert r.final.lattice is before.lattice and r.final.l0 == before.l0
    assert r.final.iteration == r.iterations == after.iteration and r.final.phase == "done"
    assert r.log[-1]["iteration"] == r.iterations and r.log[-1]["springs"] == before.lattice.edges.shape[0]
    assert r.final.kept_state == r.log[-1]["kept"] == "before_compression" and r.log[-1]["l0"] == before.l0
    assert all("kept" not in row for row in r.log[:-1])


def test_the_final_lattice_is_not_measured_again(monkeypatch):
    """The final lattice is a state already measured (the kept one here): its fill is that state's, not a third
    measurement."""
    from warp_lattice.engine.worlds import Worlds

    measured = []
    real = Worlds.fill
    monkeypatch.setattr(Worlds, "fill",
                        lambda self, w, lattice, **kw: measured.append(lattice) or real(self, w, lattice, **kw))
    r = simulate(hollowed(), "cpu")
    assert [id(x) for x in measured] == [id(r.states[n].lattice) for n in ("before_compression", "after_compression")]
    assert r.fill["final"] == r.fill["before_compression"] and r.fill["final"] is not r.fill["before_compression"]


def test_the_case_on_the_cpu_is_the_hollow_cage():
    """The lattice the rule keeps and the one it sets aside, as measured on the CPU (the numbers of the docstring)."""
    r = simulate(hollowed(), "cpu")
    before, after = r.states["before_compression"].lattice, r.states["after_compression"].lattice
    assert r.kept == {"state": "before_compression", "why": ["interior void 0.853 s > 0.85 s"]}
    assert r.fill["before_compression"]["void"] == pytest.approx(0.62, abs=0.01)
    assert before.edges.shape == (36, 2) and np.allclose(strut_lengths(before), 707.1, atol=0.5)  # a / sqrt 2
    on_edges = (np.abs(np.abs(after.positions) - 500.0) < 1e-3).sum(axis=1) >= 2
    assert on_edges.all() and r.states["after_compression"].l0 == pytest.approx(952.4, abs=0.1)


def test_without_the_rule_or_the_gate_the_run_ends_as_the_compressions_left_it():
    off = simulate(hollowed(keep_before=False), "cpu")
    assert not off.converged and off.unfilled == ["interior void 0.853 s > 0.85 s"] and off.kept is None
    assert off.final.lattice is off.states["after_compression"].lattice
    ungated = simulate(hollowed(gate=False), "cpu")
    assert ungated.converged and ungated.kept is None
    assert ungated.final.lattice is ungated.states["after_compression"].lattice


def test_where_the_lattice_before_fails_too_the_run_ends_as_the_compressions_left_it():
    """A void threshold the FCC cell misses too (0.625 s > 0.6 s; without rule 8, which would grow it on): nothing
    to give back."""
    scene = hollowed(void_max=0.6).replace(controller={"grow_refill_cap": 0.0})
    r = simulate(scene, "cpu")
    assert fill_verdict(r.fill["before_compression"], scene.params.fill) == ["interior void 0.625 s > 0.6 s"]
    assert not r.converged and r.kept is None and r.final.lattice is r.states["after_compression"].lattice
    assert r.unfilled == ["interior void 0.853 s > 0.6 s"]


def test_a_resumed_run_keeps_the_lattice_as_the_uninterrupted_one(tmp_path):
    whole = simulate(hollowed(), "cpu")
    path = tmp_path / "c.npz"
    cut = simulate(hollowed().replace(simulation={"max_iterations": 20_000}), "cpu",
                   checkpoint=CheckpointPolicy(path, at_end=True))
    assert not cut.converged and cut.kept is None and "before_compression" in cut.states
    resumed = simulate(hollowed(), "cpu", resume=path)
    assert resumed.converged and resumed.kept == whole.kept and resumed.iterations == whole.iterations
    assert np.array_equal(resumed.final.lattice.positions, whole.final.lattice.positions)
    assert np.array_equal(resumed.final.lattice.edges, whole.final.lattice.edges)
    assert resumed.log[-1] == whole.log[-1]


def test_the_usds_last_time_sample_is_the_kept_lattice(tmp_path, capsys):
    pxr = pytest.importorskip("pxr")
    usd = tmp_path / "r.usda"
    assert main(["run", "cube", "--nodes", "14", "--seed", "3", "--set", "simulation.c_D=1.05", "--quiet",
                 "--out", str(usd)]) == 0
    capsys.readouterr()
    stage = pxr.Usd.Stage.Open(str(usd))
    assert stage.GetRootLayer().customLayerData["warp_lattice:kept"] == "before_compression"
    last = read_lattice(usd)  # the last time sample
    before = read_lattice(usd, state="before_compression")
    after = read_lattice(usd, state="after_compression")
    assert np.allclose(last.positions, before.positions) and last.edges.shape == before.edges.shape == (36, 2)
    assert not np.allclose(last.positions, after.positions)


def test_the_experiment_report_counts_the_runs_that_kept_their_lattice():
    fill = {"available": True, "coverage": 1.0, "void": 0.62, "top_gap": 0.0, "nodes_outside": 0,
            "struts_outside": 0}
    recs = [{"converged": True, "kept": k, "states": {"before_compression": {"fill": fill},
                                                   "after_compression": {"fill": fill}}}
            for k in ({"state": "before_compression", "why": ["interior void 0.853 s > 0.85 s"]}, None, None)]
    after = _fill_lines(recs)[1]
    assert "3 of 3 runs converged" in after and "1 of them with its before-compression lattice" in after
    recs[1]["kept"] = recs[0]["kept"]
    assert "2 of them with their before-compression lattice" in _fill_lines(recs)[1]
    recs[0]["kept"] = recs[1]["kept"] = None
    assert "before-compression lattice" not in _fill_lines(recs)[1]


def test_the_cli_writes_the_kept_lattice_and_says_so(tmp_path, capsys):
    out = tmp_path / "x"
    code = main(["run", "cube", "--nodes", "14", "--seed", "3", "--set", "simulation.c_D=1.05", "--quiet",
                 "--report", str(tmp_path / "r.json"), "--export", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    row = next(line for line in text.splitlines() if line.startswith("final lattice"))
    assert "the lattice before compression" in row and "interior void 0.853 s > 0.85 s" in row
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["converged"] and report["kept"]["state"] == "before_compression"
    assert report["final"]["l0"] == report["states"]["before_compression"]["l0"]
    assert report["final"]["fill"]["void"] == pytest.approx(report["states"]["before_compression"]["fill"]["void"])
    kept = read_csv(out)  # the FCC cell, not the cage
    assert kept.positions.shape == (14, 3) and kept.edges.shape == (36, 2)
    assert np.allclose(strut_lengths(kept), 707.1, atol=0.5)


def test_a_checkpoint_resumes_whatever_the_rule(tmp_path):
    """The rule acts once the iterations are over: a checkpoint written with it off, or before it came, resumes."""
    path = tmp_path / "c.npz"
    simulate(hollowed(keep_before=False).replace(simulation={"max_iterations": 500}), "cpu",
             checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    check_resumable(c, hollowed())
    c.params["fill"].pop("keep_before")
    check_resumable(c, hollowed())
    check_resumable(c, hollowed(keep_before=False))
