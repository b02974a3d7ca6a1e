"""The USD's size is planned before the run (bytes per sample, expected samples) and kept within a budget."""

import json
import warnings

import numpy as np
import pytest
from pxr import Usd

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.lattice import Lattice
from warp_lattice.record.usd import LatticeStage, UsdRecorder
from warp_lattice.record.usd_size import (
    DEFAULT_BUDGET,
    human,
    parse_size,
    plan_usd,
    sample_bytes,
    struts_per_node,
)
from warp_lattice.scene.run_length import GUARD_FACTOR, expected_iterations, iteration_limit, pad_travel_iterations


def random_lattice(n, per_node, rng):
    x = rng.uniform(-500.0, 500.0, (n, 3))
    e = rng.integers(0, n, (int(3 * per_node * n), 2))
    e = np.unique(np.sort(e[e[:, 0] != e[:, 1]], axis=1), axis=0)[: int(per_node * n)]
    return Lattice(x, e.astype(np.int32))


@pytest.mark.parametrize("suffix", [".usdc", ".usda"])
@pytest.mark.parametrize("per_node", [2.0, 4.5])
def test_sample_bytes_match_what_a_sample_adds_to_the_file(tmp_path, suffix, per_node):
    rng = np.random.default_rng(1)
    n, sizes = 3000, []
    for samples in (1, 4):
        path = tmp_path / f"s{samples}{suffix}"
        stage = LatticeStage(path, 0.001, 50.0)
        nodes, struts = stage.define_lattice("/Lattice", n)
        for t in range(samples):
            lattice = random_lattice(n, per_node, rng)
            stage.write_lattice(nodes, struts, lattice, float(t))
        stage.save()
        sizes.append(path.stat().st_size)
    measured = (sizes[1] - sizes[0]) / 3
    assert measured == pytest.approx(sample_bytes(n, lattice.n_edges, suffix), rel=0.1)


def test_struts_per_node_follows_the_measured_valence():
    assert struts_per_node(100) == pytest.approx(391 / 100, rel=0.05)  # the README's cube: 391 struts
    assert struts_per_node(1000) == pytest.approx(4230 / 1000, rel=0.05)
    assert struts_per_node(10**6) == pytest.approx(4_569_773 / 10**6, rel=0.05)  # bench/NOTES.md, 2E/N 9.14


def test_expected_iterations_from_the_pad_travel():
    cube = load_scene("cube")
    assert pad_travel_iterations(cube) == 30_000  # 3 x (down + up) x 500 / 0.1
    assert 30_000 < expected_iterations(cube) < 60_000
    big = cube.replace(simulation={"nodes": 10**6})
    assert pad_travel_iterations(big) == pytest.approx(300_000, rel=1e-3)  # steps shrink above 1,000 nodes
    assert expected_iterations(big.replace(simulation={"max_iterations": 1000})) == 1000
    assert expected_iterations(cube.replace(compression={"count": 0})) == 10_000  # growth and rest only


@pytest.mark.parametrize("nodes, still, seen", [
    (100, 0.0, 11_146), (1000, 0.0, 34_222), (3000, 0.0, 73_934), (8000, 0.0, 108_243), (100_000, 0.0, 285_208),
    (1000, 0.1, 23_714), (3000, 0.1, 40_359), (8000, 0.1, 46_494)])
def test_the_spacing_paces_plan_is_near_its_runs(nodes, still, seen):
    """The spacing pace's pad is 10 times faster above 1,000 nodes, its waits are not: the plan keeps within
    -25 %/+50 % of the complete runs measured (cube, seed 1: ``bench/NOTES.md``; 1e5 on an H200), where 1.4 times the
    travel fell 5-15 times short."""
    scene = load_scene("cube").replace(simulation={"nodes": nodes, "max_iterations": 10**7},
                                       controller={"pace": "spacing", "still_fraction": still})
    assert pad_travel_iterations(scene) == pytest.approx(300 * nodes ** (1 / 3), rel=0.02)
    assert 0.75 * seen <= expected_iterations(scene) <= 1.5 * seen
    thesis = scene.replace(controller={"pace": "thesis"})
    assert expected_iterations(thesis) == int(1.4 * pad_travel_iterations(thesis))


@pytest.mark.parametrize("nodes, seen, rule_12", [(100, 9_530, True), (1000, 16_931, True), (8000, 24_372, True),
                                                   (8000, 27_185, True), (10**6, 89_803, False)])
def test_the_fast_presets_plan_is_near_its_runs(nodes, seen, rule_12):
    """With the holds' own still test (--preset fast) runs are shorter than with the still test alone: the plan keeps
    within -10 %/+25 % of the complete runs measured (cube, seeds 1 and 2 at 8,000; 10^6 on an H200), where the still
    test's 8.5 times the travel was 1.2-2.8 times too long. The plan does not model rule 12: where ``rule_12`` is
    False the run was measured before the preset had it (at 10^6 its check in every relax took 139,925 iterations
    on an H100, 1.5 times the plan; the preset's last-relax check is still to be measured there)."""
    from warp_lattice.scene.presets import preset_values

    scene = load_scene("cube").replace(**preset_values("fast")).replace(
        simulation={"nodes": nodes, "max_iterations": 10**7}, controller={"refill_settled_check": rule_12})
    assert 0.9 * seen <= expected_iterations(scene) <= 1.25 * seen


@pytest.mark.parametrize("nodes", [100, 20_000, 10**6, 10**7])
def test_the_default_plan_stays_within_1_gb_at_any_n(nodes):
    plan = plan_usd(load_scene("cube").replace(simulation={"nodes": nodes}), ".usdc")
    if nodes < 10**6:
        assert plan.total_bytes <= DEFAULT_BUDGET and plan.budget == DEFAULT_BUDGET
        assert plan.samples >= 2 and plan.timeline
    else:  # a sample alone is 215 MB (10^6) or 2.2 GB (10^7): the two states and the final lattice, no timeline
        assert not plan.timeline and plan.squeezed and plan.samples == 1
        assert "leaves no room for a timeline" in plan.describe("x.usdc")
    if nodes == 20_000:
        assert plan.stride > 1 and "1 in" in plan.describe("x.usdc")


def test_an_explicit_every_is_taken_as_asked_and_said_over_budget():
    scene = load_scene("cube").replace(simulation={"nodes": 10**6})
    plan = plan_usd(scene, ".usdc", explicit=True)
    assert plan.stride == 1 and plan.over_budget and plan.total_bytes > 10 * DEFAULT_BUDGET
    assert "over the 1 GB budget" in plan.describe("big.usdc")
    states = plan_usd(scene, ".usdc", timeline=False)
    assert states.samples == 1 and states.total_bytes < 4 * states.sample_bytes
    assert "the two states and the final lattice" in states.describe("big.usdc")
    assert plan_usd(scene, ".usdc", budget=None).stride == 1


def test_parse_size_and_human():
    assert parse_size("1G") == 1e9 and parse_size("500M") == 5e8 and parse_size("2.5GB") == 2.5e9
    assert parse_size("123456") == 123456 and parse_size("none") is None and parse_size("0") is None
    with pytest.raises(ValueError):
        parse_size("lots")
    assert human(1.25e6) == "1.2 MB" and human(13e6) == "13 MB" and human(1.1e9) == "1.1 GB" and human(512) == "512 B"


@pytest.fixture(scope="module")
def cube8():
    return load_scene("cube").replace(simulation={"nodes": 8, "seed": 1}, output={"every": 1000})


def times_and_iterations(path):
    stage = Usd.Stage.Open(str(path))
    attr = stage.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
    times = attr.GetTimeSamples()
    return stage, times, [attr.Get(t) for t in times]


def test_a_stride_keeps_every_kth_sample_and_the_last(tmp_path, cube8):
    all_, some = UsdRecorder(tmp_path / "all.usdc"), UsdRecorder(tmp_path / "some.usdc", stride=3)
    result = simulate(cube8, "cpu", recorders=[all_, some])
    _, _, every = times_and_iterations(tmp_path / "all.usdc")
    stage, times, kept = times_and_iterations(tmp_path / "some.usdc")
    assert times == list(map(float, range(len(kept))))  # time codes stay consecutive
    assert kept == every[::3] + ([every[-1]] if (len(every) - 1) % 3 else [])
    assert kept[-1] == result.iterations and some.samples_written == len(kept) and some.received == len(every)
    assert stage.GetPrimAtPath("/Lattice/States/after_compression")


def test_states_only_writes_the_final_lattice_and_the_states(tmp_path, cube8):
    rec = UsdRecorder(tmp_path / "s.usdc", timeline=False)
    result = simulate(cube8, "cpu", recorders=[rec])
    stage, times, kept = times_and_iterations(tmp_path / "s.usdc")
    assert kept == [result.iterations] and times == [0.0]
    for name in ("before_compression", "after_compression"):
        assert stage.GetPrimAtPath(f"/Lattice/States/{name}/Struts")


def test_the_budget_stops_the_timeline_but_keeps_the_states_and_the_last_sample(tmp_path, cube8):
    cost = sample_bytes(8, 12, ".usdc")
    rec = UsdRecorder(tmp_path / "b.usdc", budget=10 * cost)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(cube8, "cpu", recorders=[rec])
    stage, times, kept = times_and_iterations(tmp_path / "b.usdc")
    assert rec.received > len(kept) and kept[-1] == result.iterations
    assert rec.budget_hit_at is not None and rec.bytes_planned <= 10 * cost + cost
    assert sum("budget is reached at iteration" in str(w.message) for w in caught) == 1
    assert stage.GetPrimAtPath("/Lattice/States/before_compression/Nodes")


def test_the_cli_says_the_plan_before_the_run_and_reports_the_real_size(tmp_path, capsys):
    out, report = tmp_path / "c.usdc", tmp_path / "c.json"
    assert main(["run", "cube", "--nodes", "8", "--seed", "1", "--out", str(out), "--report", str(report)]) == 0
    captured = capsys.readouterr()
    first = captured.err.splitlines()[0]
    assert first.startswith(f"warp-lattice: USD {str(out)!r}: about ") and "samples (every 500 of an expected" in first
    usd = json.loads(report.read_text())["usd"]
    assert usd["bytes"] == out.stat().st_size and usd["samples"] == usd["samples_received"]
    assert 0.3 < usd["planned_bytes"] / usd["bytes"] < 3
    assert "planned about" in next(line for line in captured.out.splitlines() if line.startswith("usd"))


def test_the_cli_budget_and_states_only_flags(tmp_path, capsys):
    out = tmp_path / "c.usdc"
    assert main(["run", "cube", "--nodes", "8", "--out", str(out), "--states-only", "--quiet"]) == 0
    assert times_and_iterations(out)[1] == [0.0]
    assert main(["run", "cube", "--nodes", "8", "--out", str(out), "--usd-budget", "lots", "--quiet"]) == 2
    assert "--usd-budget 'lots' is not a size" in capsys.readouterr().err
    assert main(["run", "cube", "--nodes", "8", "--out", str(out), "--usd-budget", "40k", "--every", "100"]) == 0
    assert "budget is reached" not in capsys.readouterr().err  # --every asked for every sample: no cap


def test_frames_aims_at_about_that_many_samples(tmp_path):
    report = tmp_path / "r.json"
    assert main(["run", "cube", "--nodes", "8", "--seed", "1", "--frames", "20", "--report", str(report),
                 "--quiet"]) == 0
    rows = len(json.loads(report.read_text())["log"])
    assert 10 <= rows <= 30, rows


def test_the_automatic_guard_follows_the_expected_length():
    """max_iterations = 0 (the default) guards at GUARD_FACTOR (4) times the expected length, at least 400,000: the
    thesis pace at 10^6 nodes gets room for its complete run (more than 400,000 iterations), a given limit is kept."""
    cube = load_scene("cube")
    assert cube.params.simulation.max_iterations == 0
    assert iteration_limit(cube) == 400_000  # 100 nodes: 42,000 expected
    big = cube.replace(simulation={"nodes": 1_000_000})
    assert iteration_limit(big) == GUARD_FACTOR * expected_iterations(big, capped=False) > 1_000_000
    assert expected_iterations(big) == expected_iterations(big, capped=False)
    assert iteration_limit(big.replace(simulation={"max_iterations": 5000})) == 5000


def test_a_run_stops_at_its_given_limit_and_the_report_names_the_guard():
    from warp_lattice.record.report import report_dict

    scene = load_scene("cube").replace(simulation={"nodes": 30, "max_iterations": 700})
    r = simulate(scene, "cpu", handle_signals=False)
    assert r.iterations == 700 and not r.converged
    assert report_dict(r, scene)["iteration_limit"] == 700
    auto = scene.replace(simulation={"max_iterations": 0})
    assert report_dict(r, auto)["iteration_limit"] == 400_000
