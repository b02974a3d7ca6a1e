"""The gather pass (default) and the scatter pass (spring buffer + atomics) compute the same iteration."""

import numpy as np
import pytest

from warp_lattice.envelope import primitive_envelope
from warp_lattice.iteration import StepConstants, Stepper
from warp_lattice.state import LatticeState


def stepper(points, device, force_pass, verlet_skin=0.25):
    state = LatticeState(points, device, edge_capacity=4 * len(points))
    return Stepper(state, primitive_envelope("box", 1000.0), StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0),
                   force_pass=force_pass, verlet_skin=verlet_skin)


@pytest.mark.parametrize("n", [50, 400])
def test_gather_and_scatter_agree_over_iterations(device, n):
    rng = np.random.default_rng(n)
    pts = rng.uniform(-500, 500, (n, 3))
    l0 = 1.1 * 1000 / n ** (1 / 3)
    a, b = stepper(pts, device, "gather"), stepper(pts, device, "scatter")
    mv_a = mv_b = 0.0
    for it in range(6):
        sa, sb = a.step(l0, 500.0 - it, mv_a), b.step(l0, 500.0 - it, mv_b)
        assert (sa.springs, sa.min_valence, sa.max_valence) == (sb.springs, sb.min_valence, sb.max_valence)
        np.testing.assert_array_equal(a.springs_now(), b.springs_now())
        np.testing.assert_array_equal(a.state.valence.numpy(), b.state.valence.numpy())
        # the same terms summed in another order: float32 rounding only, which can let a node reach a wall one
        # iteration earlier; 1e-3 of the spacing bounds it over 6 iterations from a random (far from settled) start
        np.testing.assert_allclose(a.state.positions(), b.state.positions(), rtol=0, atol=1e-3 * l0)
        assert sa.max_speed == pytest.approx(sb.max_speed, rel=1e-4, abs=1e-5)
        mv_a, mv_b = 2 * sa.springs / n, 2 * sb.springs / n


def test_gather_springs_on_demand_match_brute_force(device):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-500, 500, (300, 3))
    st = stepper(pts, device, "gather")
    st.state.edges = st.state.edges[:2]  # too small: springs_now must regrow, not truncate
    st._record()
    stats = st.step(180.0 / 1.15, 500.0, 0.0)
    t = pts.astype(np.float32)  # v = 0 on the first iteration: t = x
    d2 = ((t[:, None] - t[None]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 <= np.float32(180.0) ** 2, k=1))
    got = st.springs_now()
    np.testing.assert_array_equal(got, np.column_stack([i, j]))
    assert stats.springs == len(i) and st.state.regrowths >= 1


@pytest.mark.parametrize("skin", [0.05, 0.25])
def test_verlet_list_gives_the_springs_of_a_fresh_grid_every_iteration(device, skin):
    """Growing l0 and a kick: the list must be rebuilt in time, so no spring within D is ever missed."""
    n = 300
    rng = np.random.default_rng(11)
    pts = rng.uniform(-500, 500, (n, 3))
    a, b = stepper(pts, device, "gather", verlet_skin=skin), stepper(pts, device, "gather", verlet_skin=0.0)
    assert a.verlet and not b.verlet
    l0, mv = 0.6 * 1000 / n ** (1 / 3), 0.0
    for it in range(60):
        if it == 30:
            for s in (a, b):
                s.kick(5.0, 7)
        sa, sb = a.step(l0, 500.0, mv), b.step(l0, 500.0, mv)
        np.testing.assert_array_equal(a.springs_now(), b.springs_now())
        assert (sa.springs, sa.min_valence, sa.max_valence) == (sb.springs, sb.min_valence, sb.max_valence)
        # compare the next iteration from identical states, so only summation order can differ
        b.state.x.assign(a.state.x)
        b.state.v.assign(a.state.v)
        b.state.clearance.assign(a.state.clearance)
        b._speeds = a._speeds
        mv = 2 * sa.springs / n
        l0 += 0.8  # D grows: the skin is eaten from both ends
    assert a.list_builds >= 2  # the kick forces one
    if skin == 0.25:
        assert a.list_builds < 60  # rebuilt when needed, not every iteration


def test_reordered_slots_give_the_same_lattice_in_node_order(device):
    n = 400
    rng = np.random.default_rng(5)
    pts = rng.uniform(-500, 500, (n, 3))
    a = stepper(pts, device, "gather", verlet_skin=0.1)
    b = stepper(pts, device, "gather", verlet_skin=0.1)
    b.reorder_every = 1
    l0, mv = 1000 / n ** (1 / 3), 0.0
    for _ in range(15):
        sa, sb = a.step(l0, 500.0, mv), b.step(l0, 500.0, mv)
        assert (sa.springs, sa.min_valence, sa.max_valence) == (sb.springs, sb.min_valence, sb.max_valence)
        np.testing.assert_array_equal(a.springs_now(), b.springs_now())
        np.testing.assert_array_equal(a.state.valences(), b.state.valences())
        np.testing.assert_allclose(a.state.positions(), b.state.positions(), rtol=0, atol=1e-3 * l0)
        mv = 2 * sa.springs / n
    assert b.reorders >= 2
    ids = b.state.ids.numpy()
    assert sorted(ids) == list(range(n)) and (ids != np.arange(n)).any()
