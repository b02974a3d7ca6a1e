"""The spring set equals the brute-force O(N^2) pair set; valence is the degree; overflow regrows."""

import numpy as np
import pytest
from warp_lattice.kernels import rows

from warp_lattice.engine.iteration import StepConstants
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.scene.envelope import primitive_envelope


def brute_force_pairs(t: np.ndarray, threshold: float) -> np.ndarray:
    t = t.astype(np.float32)
    d2 = ((t[:, None, :] - t[None, :, :]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 <= np.float32(threshold) ** 2, k=1))
    return np.column_stack([i, j]).astype(np.int32)


def make_stepper(points, device, capacity, spacing=100.0):
    env = primitive_envelope("box", 1000.0)
    state = LatticeState(points, device, edge_capacity=capacity)
    return Stepper.one(state, env, StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, spacing), graph=False)


def springs_at(st: Stepper, threshold: float) -> np.ndarray:
    """The springs within ``threshold`` of the positions (v = 0: t = x), from a list built for them; the valences
    of the gather pass into ``st.state.valence``."""
    st._set_inputs(np.array([threshold / 1.15]), np.array([500.0]), np.array([9.0]), 0.0)
    st._wf_view[0, rows.WF_THRESHOLD] = threshold  # exactly, not through l0
    st.threshold[0] = threshold
    st._predict()
    st.ensure_list()
    st._forces_to_stats()
    return st.springs_of_one()


@pytest.mark.parametrize("n,threshold", [(200, 150.0), (500, 90.0), (64, 400.0)])
def test_springs_equal_brute_force(device, n, threshold):
    rng = np.random.default_rng(n)
    pts = rng.uniform(-500, 500, (n, 3))
    st = make_stepper(pts, device, capacity=50 * n)
    got = springs_at(st, threshold)
    want = brute_force_pairs(pts, threshold)
    np.testing.assert_array_equal(got, want)
    deg = np.bincount(want.ravel(), minlength=n)
    np.testing.assert_array_equal(st.state.valences(), deg)


def test_overflow_regrows_and_gives_the_same_springs(device):
    rng = np.random.default_rng(7)
    pts = rng.uniform(-500, 500, (300, 3))
    small = make_stepper(pts, device, capacity=3)
    got = springs_at(small, 200.0)
    assert small.state.regrowths >= 1
    assert small.state.edge_capacity >= len(got)
    np.testing.assert_array_equal(got, brute_force_pairs(pts, 200.0))
