"""Runtime invariants: each fault is forced (a NaN, a node thrown out of the envelope, a tiny spring buffer) and the
run must stop at the last good state, or, for the buffer, regrow and give the same lattice."""

import json

import numpy as np
import pytest
from run_helpers import after_iteration

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.engine.checkpoint import read_checkpoint
from warp_lattice.engine.invariants import InvariantChecker
from warp_lattice.engine.simulate import CheckpointPolicy, Checks
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.errors import InvariantError


def cube(n=20, iterations=600, every=100, **simulation):
    return load_scene("cube").replace(simulation={"nodes": n, "max_iterations": iterations, **simulation},
                                      output={"every": every})


def inject(monkeypatch, at: int, fault):
    """Call ``fault(stepper)`` right after the ``at``-th iteration (before that iteration's checks)."""
    after_iteration(monkeypatch, at, fault)


def set_node(array, slot, value):
    data = array.numpy()
    data[slot] = value
    array.assign(data)


def test_nan_stops_the_run_at_the_last_good_state(device, monkeypatch, tmp_path):
    inject(monkeypatch, 250, lambda s: set_node(s.state.v, 3, np.nan))
    ckpt = tmp_path / "c.npz"
    with pytest.raises(InvariantError) as info:
        simulate(cube(), device, checkpoint=CheckpointPolicy(ckpt, every=100))
    msg, result = str(info.value), info.value.result
    assert "run stopped at iteration 300 (phase grow): non-finite " in msg and "velocity at node" in msg
    assert "the last good check was at iteration 200" in msg and "sample of iteration 200" in msg
    assert "(iteration 200) resumes the last good state" in msg
    assert result.final.iteration == 200 and np.isfinite(result.final.lattice.positions).all()
    assert result.fault["kind"] == "non_finite" and result.fault["last_good_iteration"] == 200
    assert not result.converged and [row["iteration"] for row in result.log] == [100, 200]
    assert read_checkpoint(ckpt).iteration == 200  # the bad state never overwrote the good checkpoint


def test_the_node_is_named_in_input_order(device, monkeypatch):
    slot = {}

    def fault(stepper):
        ids = stepper.state.ids.numpy()
        slot["node"] = int(ids[5])
        set_node(stepper.state.x, 5, np.inf)

    inject(monkeypatch, 100, fault)
    with pytest.raises(InvariantError) as info:
        simulate(cube(), device)
    assert info.value.fault["first_node"] == slot["node"]
    assert f"non-finite position at node {slot['node']}" in str(info.value)


def test_an_escaped_node_stops_the_run(device, monkeypatch):
    inject(monkeypatch, 300, lambda s: set_node(s.state.x, 2, (3000.0, 0.0, 0.0)))
    with pytest.raises(InvariantError) as info:
        simulate(cube(), device, checks=Checks(every=100, inside_every=100))
    msg = str(info.value)
    assert "run stopped at iteration 300" in msg and "1 node outside the envelope or above the pad" in msg
    assert info.value.fault["excess"] == pytest.approx(2500.0, rel=1e-3)
    assert info.value.result.final.iteration == 200


def test_a_node_above_the_pad_is_escaped(device):
    """The checker alone: a node inside the cube but 1 unit above the pad is out, 1e-3 above is within tolerance."""
    from warp_lattice.scene.envelope import primitive_envelope

    env = primitive_envelope("box", 1000.0)
    state = LatticeState(np.array([[0.0, 0.0, 101.0], [0.0, 0.0, 100.001], [0.0, 0.0, -400.0]]), device, 8)
    checker = InvariantChecker(state, env, L=1000.0)
    v = checker.inside(pad_height=100.0)
    assert v is not None and v.nodes == 1 and v.first == 0 and v.excess == pytest.approx(1.0, rel=1e-3)
    assert checker.inside(pad_height=500.0) is None and checker.finite() is None


def test_a_clean_run_counts_its_checks(device):
    r = simulate(cube(iterations=1000, every=500), device, checks=Checks(every=50, inside_every=250))
    inv = r.invariants
    assert inv["checks"] == 20 and inv["inside_checks"] >= 4
    assert inv["non_finite"] == inv["escaped"] == inv["truncated_snapshots"] == 0 and r.fault is None


def test_a_tiny_spring_buffer_regrows_and_changes_nothing(device):
    """Springs are never truncated: the buffer starts at 0.01 a node and grows; the lattice is the same."""
    scene = load_scene("cube").replace(simulation={"nodes": 27, "max_iterations": 3000}, output={"every": 500})
    tiny = simulate(scene.replace(simulation={"edge_capacity_per_node": 0.01}), device)
    normal = simulate(scene, device)
    assert tiny.spring_buffer_regrowths >= 1 and tiny.invariants["truncated_snapshots"] == 0
    assert tiny.final.lattice.n_edges > 27
    assert np.array_equal(tiny.final.lattice.edges, normal.final.lattice.edges)
    assert np.array_equal(tiny.final.lattice.positions, normal.final.lattice.positions)


def test_the_cli_reports_a_fault_in_one_line(monkeypatch, tmp_path, capsys):
    inject(monkeypatch, 150, lambda s: set_node(s.state.v, 0, np.nan))
    report = tmp_path / "r.json"
    code = main(["run", "cube", "--nodes", "20", "--max-iterations", "500", "--every", "100", "--report", str(report),
                 "--quiet"])
    err = capsys.readouterr().err.splitlines()
    assert code == 3 and len(err) == 1 and err[0].startswith("warp-lattice: error: run stopped at iteration 200")
    data = json.loads(report.read_text())
    assert data["reliability"]["fault"]["kind"] == "non_finite" and data["final"]["iteration"] == 100
    assert data["converged"] is False


def test_a_wrapped_valence_sum_raises(device):
    """An int32 valence sum that wrapped (past 2^31) is refused, not turned into a spring count and a k."""
    from warp_lattice.kernels import rows

    from warp_lattice.engine.iteration import StepConstants, sample_inside
    from warp_lattice.engine.stepper import WorldSpec
    from warp_lattice.errors import CapacityError
    from warp_lattice.scene.scale import run_scale

    scene = cube(n=50)
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          sc.spacing)
    pos = sample_inside(env, 50, np.random.default_rng(1), device)
    for step in ("step", "step_one"):
        st = Stepper([WorldSpec(pos, env, const)], device, 400)
        init = st._stats_init.numpy()
        init[:, rows.WS_DEGREE_SUM] = -2**31
        st._stats_init.assign(init)
        with pytest.raises(CapacityError, match="valence sum overflowed"):
            if step == "step":
                st.step(np.array([300.0]), np.array([1000.0]), np.zeros(1))
            else:
                st.step_one(300.0, 1000.0, 0.0)


def test_a_node_beyond_every_query_reach_is_escaped(device):
    """A node farther from every face than the checker's query reach (several diagonals) is outside, not inside."""
    from warp_lattice.scene.envelope import primitive_envelope

    env = primitive_envelope("box", 1000.0)
    state = LatticeState(np.array([[0.0, 0.0, 0.0], [-1.0e5, 2.0e4, 100.0], [0.0, 0.0, -400.0]]), device, 8)
    checker = InvariantChecker(state, env, L=1000.0)
    v = checker.inside(pad_height=500.0)
    assert v is not None and v.nodes == 1 and v.first == 1 and v.excess == pytest.approx(checker.max_dist, rel=1e-6)
