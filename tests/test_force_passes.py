"""The gather pass (default) and the scatter pass (spring buffer + atomics) compute the same iteration."""

import numpy as np
import pytest

from warp_lattice.envelope import primitive_envelope
from warp_lattice.iteration import StepConstants, Stepper
from warp_lattice.state import LatticeState


def stepper(points, device, force_pass):
    state = LatticeState(points, device, edge_capacity=4 * len(points))
    return Stepper(state, primitive_envelope("box", 1000.0), StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0),
                   force_pass=force_pass)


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
