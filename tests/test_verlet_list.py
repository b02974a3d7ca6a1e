"""The Verlet candidate list gives the springs of a brute-force pair search at every iteration (growing D, a kick),
whatever its skin, and sorting the slots changes nothing in node order."""

import numpy as np
import pytest

from warp_lattice.engine.iteration import StepConstants
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.scene.envelope import primitive_envelope


def stepper(points, device, verlet_skin=0.25, reorder_every=0, capacity=None):
    state = LatticeState(points, device, edge_capacity=capacity or 4 * len(points))
    return Stepper.one(state, primitive_envelope("box", 1000.0), StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0),
                       verlet_skin=verlet_skin, reorder_every=reorder_every)


def brute_force(st: Stepper, threshold: float) -> np.ndarray:
    """Every pair of this iteration's temporary positions within ``threshold`` (float32 distances), node order."""
    t = st.state.node_order(st.state.t.numpy())
    d2 = ((t[:, None] - t[None]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 <= np.float32(threshold) ** 2, k=1))
    return np.column_stack([i, j]).astype(np.int32)


@pytest.mark.parametrize("skin", [0.0, 0.05, 0.25])
def test_the_list_gives_the_springs_of_a_fresh_search_every_iteration(device, skin):
    """Growing l0 and a kick: the list must be rebuilt in time, so no spring within D is ever missed."""
    n = 300
    pts = np.random.default_rng(11).uniform(-500, 500, (n, 3))
    st = stepper(pts, device, verlet_skin=skin)
    l0, mv = 0.6 * 1000 / n ** (1 / 3), 0.0
    for it in range(60):
        if it == 30:
            st.kick(5.0, 7)
        s = st.step_one(l0, 500.0, mv)
        want = brute_force(st, st.threshold[0])
        np.testing.assert_array_equal(st.springs_of_one(), want)
        assert s.springs == len(want)
        np.testing.assert_array_equal(st.state.valences(), np.bincount(want.ravel(), minlength=n))
        mv = 2 * s.springs / n
        l0 += 0.8  # D grows: the skin is eaten from both ends
    assert st.list_builds >= 2  # the kick forces one
    if skin == 0.0:
        assert st.list_builds == 60
    if skin == 0.25:
        assert st.list_builds < 60  # rebuilt when needed, not every iteration


def test_springs_on_demand_regrow_the_buffer(device):
    pts = np.random.default_rng(3).uniform(-500, 500, (300, 3))
    st = stepper(pts, device, capacity=2)  # too small: springs_now must regrow, not truncate
    stats = st.step_one(180.0 / 1.15, 500.0, 0.0)
    want = brute_force(st, st.threshold[0])
    np.testing.assert_array_equal(st.springs_of_one(), want)
    assert stats.springs == len(want) and st.state.regrowths >= 1


def test_reordered_slots_give_the_same_lattice_in_node_order(device):
    n = 400
    pts = np.random.default_rng(5).uniform(-500, 500, (n, 3))
    a = stepper(pts, device, verlet_skin=0.1)
    b = stepper(pts, device, verlet_skin=0.1, reorder_every=1)
    l0, mv = 1000 / n ** (1 / 3), 0.0
    for _ in range(15):
        sa, sb = a.step_one(l0, 500.0, mv), b.step_one(l0, 500.0, mv)
        assert sa == sb
        np.testing.assert_array_equal(a.springs_of_one(), b.springs_of_one())
        np.testing.assert_array_equal(a.state.valences(), b.state.valences())
        np.testing.assert_array_equal(a.state.positions(), b.state.positions())  # fixed-point sums: exact
        mv = 2 * sa.springs / n
    assert b.reorders >= 2
    ids = b.state.ids.numpy()
    assert sorted(ids) == list(range(n)) and (ids != np.arange(n)).any()


def test_springs_from_the_current_positions(device):
    """simulation.spring_positions = "current": an iteration's springs and forces are taken at x, not at x + v."""
    from warp_lattice import load_scene, simulate
    from warp_lattice.errors import ParamError

    n = 200
    pts = np.random.default_rng(8).uniform(-500, 500, (n, 3))
    state = LatticeState(pts, device, edge_capacity=8 * n)
    st = Stepper.one(state, primitive_envelope("box", 1000.0),
                     StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0, look_ahead=0.0))
    l0, mv = 0.9 * 1000 / n ** (1 / 3), 0.0
    for _ in range(20):
        x_before = state.positions().astype(np.float32)
        s = st.step_one(l0, 500.0, mv)
        np.testing.assert_array_equal(state.node_order(state.t.numpy()), x_before)  # t = x: no look-ahead
        assert s.springs == len(brute_force(st, st.threshold[0])) and np.abs(state.velocities()).max() > 0
        mv = 2 * s.springs / n
    run = simulate(load_scene("cube").replace(simulation={"nodes": 20, "seed": 2, "spring_positions": "current"}),
                   device)
    assert run.converged
    with pytest.raises(ParamError, match="spring_positions"):
        load_scene("cube").replace(simulation={"spring_positions": "ahead"})
