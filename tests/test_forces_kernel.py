"""Spring forces (SPEC.md, one iteration, step 3) against a NumPy float64 reference of the force law: the law
(``forces.spring_force``) per spring, and the gather pass of the stepper per node."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import forces

wp.set_module_options({"enable_backward": False})  # as the project's kernel modules

C_D, RATIO = 1.15, 0.025


def magnitude(d, l0, D, k, k_a):
    """Signed magnitude along the unit vector from partner to node: > 0 repels, < 0 attracts."""
    d = np.asarray(d, dtype=np.float64)
    m = 0.5 * (l0 + D)
    return np.select([d < l0, d <= m, d <= D], [k * (l0 - d), -k_a * (d - l0), -k_a * (D - d)], 0.0)


def reference(t, edges, l0, D, k, k_a):
    t = t.astype(np.float64)
    delta = t[edges[:, 0]] - t[edges[:, 1]]
    d = np.linalg.norm(delta, axis=1)
    fi = magnitude(d, l0, D, k, k_a)[:, None] * delta / d[:, None]
    f = np.zeros_like(t)
    np.add.at(f, edges[:, 0], fi)
    np.add.at(f, edges[:, 1], -fi)
    return f


@wp.kernel
def spring_forces(t: wp.array(dtype=wp.vec3), edges: wp.array(dtype=wp.vec2i), l0: float, threshold: float, k: float,
                  k_a: float, f: wp.array(dtype=wp.vec3)):
    """The force law of each listed spring on both its ends (a test's own launcher of ``forces.spring_force``)."""
    e = wp.tid()
    i = edges[e][0]
    j = edges[e][1]
    fi = forces.spring_force(t[i] - t[j], l0, threshold, k, k_a)
    wp.atomic_add(f, i, fi)
    wp.atomic_sub(f, j, fi)


def launch(t, edges, l0, D, k, k_a, device):
    tw = wp.array(t.astype(np.float32), dtype=wp.vec3, device=device)
    ew = wp.array(edges.astype(np.int32), dtype=wp.vec2i, device=device)
    f = wp.zeros(len(t), dtype=wp.vec3, device=device)
    wp.launch(spring_forces, len(edges), inputs=[tw, ew, l0, D, k, k_a], outputs=[f], device=device)
    return f.numpy().astype(np.float64)


def pair_force(d, l0, device, k=0.2):
    """Force on node 0 of a pair at distance d along +x (node 0 at the origin, node 1 at +d)."""
    t = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]])
    f = launch(t, np.array([[0, 1]]), l0, C_D * l0, k, RATIO * k, device)
    np.testing.assert_allclose(f[0], -f[1], atol=1e-7)
    assert abs(f[0, 1]) < 1e-7 and abs(f[0, 2]) < 1e-7
    return f[0, 0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_springs_match_reference(device, seed):
    rng = np.random.default_rng(seed)
    n, l0 = 60, 100.0
    D = C_D * l0
    t = rng.uniform(0.0, 260.0, (n, 3)).astype(np.float32)
    # every pair of a small dense cloud: many springs per node, distances on both sides of l0, m and D
    i, j = np.triu_indices(n, k=1)
    edges = np.column_stack([i, j])
    rng.shuffle(edges)
    edges = edges[:900]
    k = 1.0 / rng.uniform(3.0, 12.0)
    got = launch(t, edges, l0, D, k, RATIO * k, device)
    want = reference(t, edges, l0, D, k, RATIO * k)
    d = np.linalg.norm(t[edges[:, 0]].astype(float) - t[edges[:, 1]], axis=1)
    assert (d < l0).any() and ((d > l0) & (d <= D)).any() and (d > D).any()
    assert np.bincount(edges.ravel(), minlength=n).min() >= 10
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * k * l0)
    # equal and opposite: the forces of a closed set of springs sum to zero
    np.testing.assert_allclose(got.sum(axis=0), 0.0, atol=1e-3 * k * l0)


def test_regime_signs(device):
    l0 = 100.0
    D = C_D * l0
    m = 0.5 * (l0 + D)
    # node 1 sits at +x: a positive force on node 0 would pull it towards node 1
    assert pair_force(0.5 * l0, l0, device) < 0  # repulsion pushes node 0 away (towards -x)
    assert pair_force(0.5 * (l0 + m), l0, device) > 0  # rising attraction pulls together
    assert pair_force(0.5 * (m + D), l0, device) > 0  # falling attraction pulls together
    assert pair_force(1.2 * D, l0, device) == 0.0  # nothing beyond D


def test_magnitudes_of_each_regime(device):
    l0, k = 100.0, 0.2
    D = C_D * l0
    m = 0.5 * (l0 + D)
    k_a = RATIO * k
    for d, want in [(40.0, -k * (l0 - 40.0)), (103.0, k_a * (103.0 - l0)), (113.0, k_a * (D - 113.0))]:
        assert pair_force(d, l0, device, k) == pytest.approx(want, rel=1e-5)
    # k_a is 0.025 k: just below l0 the repulsion is 40x the attraction just above it
    eps = 1.0
    assert -pair_force(l0 - eps, l0, device, k) / pair_force(l0 + eps, l0, device, k) == pytest.approx(40.0, rel=1e-4)
    assert m == pytest.approx(l0 * (1 + (C_D - 1) / 2))


def test_continuity_at_midpoint_and_zero_at_threshold(device):
    l0, k = 100.0, 0.2
    D = C_D * l0
    m = 0.5 * (l0 + D)
    peak = RATIO * k * (m - l0)
    below, above = pair_force(m - 1e-3, l0, device, k), pair_force(m + 1e-3, l0, device, k)
    assert below == pytest.approx(peak, rel=1e-3) and above == pytest.approx(peak, rel=1e-3)
    assert abs(pair_force(D - 1e-3, l0, device, k)) < 1e-3 * peak
    assert pair_force(D + 1e-2, l0, device, k) == 0.0
    # the attraction is largest at m: the tent's peak
    ds = np.linspace(l0 + 0.5, D - 0.5, 15)
    assert max(pair_force(d, l0, device, k) for d in ds) <= peak * (1 + 1e-5)


def test_forces_sum_over_springs_per_node(device):
    """A hub with springs in several regimes gets the vector sum; each partner the opposite of its own."""
    l0, k = 100.0, 0.25
    D = C_D * l0
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [1, 1, 1]], float)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    dist = np.array([60.0, 104.0, 112.0, 90.0, 200.0, 101.0])
    t = np.vstack([[0.0, 0.0, 0.0], dirs * dist[:, None]])
    edges = np.column_stack([np.zeros(6, int), np.arange(1, 7)])
    got = launch(t, edges, l0, D, k, RATIO * k, device)
    want = reference(t, edges, l0, D, k, RATIO * k)
    np.testing.assert_allclose(got, want, atol=1e-5)
    hub = -(magnitude(dist, l0, D, k, RATIO * k)[:, None] * dirs).sum(axis=0)  # unit vectors point hub -> partner
    np.testing.assert_allclose(got[0], hub, atol=1e-5)
    np.testing.assert_allclose(got[5], 0.0, atol=1e-7)  # the spring beyond D


def test_coincident_nodes_get_no_force(device):
    t = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    f = launch(t, np.array([[0, 1]]), 100.0, 115.0, 0.2, 0.005, device)
    assert np.isfinite(f).all() and (f == 0).all()


@pytest.mark.parametrize("mean_valence,k", [(4.0, 0.25), (0.0, 1.0), (0.5, 1.0)])
def test_stepper_uses_k_from_previous_mean_valence(device, mean_valence, k):
    """The gather pass of the stepper: each node's springs among its candidates and their force sum, added to v,
    with k = 1 / max(mean valence, min_mean_valence) and k_a = attraction_ratio * k."""
    from warp_lattice.engine.iteration import StepConstants
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper
    from warp_lattice.scene.envelope import primitive_envelope

    rng = np.random.default_rng(5)
    pts = rng.uniform(-150.0, 150.0, (40, 3))
    state = LatticeState(pts, device, edge_capacity=2000)
    st = Stepper.one(state, primitive_envelope("box", 1000.0), StepConstants(C_D, RATIO, 0.95, 1.0, 2.0, 100.0),
                     graph=False)
    l0 = 100.0
    st._set_inputs(np.array([l0]), np.array([500.0]), np.array([mean_valence]), 0.0)
    st._predict()
    st.ensure_list()
    wp.launch(forces.gather, 40, inputs=[state.t, state.candidates, state.candidate_count, st.start_dev, st.active,
                                         st.wf, st.geometry.force_scale, state.v, state.valence, 0, state.cut],
              device=device)
    pairs = st.springs_of_one()
    assert len(pairs) > 40
    want = reference(pts.astype(np.float32), pairs, l0, C_D * l0, k, RATIO * k)
    np.testing.assert_allclose(state.velocities(), want, rtol=1e-4, atol=1e-4 * k * l0)
    np.testing.assert_array_equal(state.valences(), np.bincount(pairs.ravel(), minlength=40))
