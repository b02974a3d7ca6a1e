"""The thesis's dynamic gravity test (Appendix I.10): kernels on each device, measurements on CPU."""

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from warp_lattice.analysis.structure import default_gravity, dynamic_gravity_test
from warp_lattice.lattice import Lattice

K = 1.0 / 12.0


def simple_cubic(n=3, side=1000.0):
    g = np.linspace(0.0, side, n)
    p = np.array(list(itertools.product(g, g, g)))
    e = np.array(sorted(cKDTree(p).query_pairs(side / (n - 1) * 1.001)))
    return Lattice(p, e)


def tetrahedron(a=1000.0):
    r3 = math.sqrt(3)
    p = np.array([[0, 0, 0], [a, 0, 0], [a / 2, a * r3 / 2, 0], [a / 2, a * r3 / 6, a * math.sqrt(2 / 3)]])
    return Lattice(p, [(i, j) for i in range(4) for j in range(i + 1, 4)])


def octahedron_on_face(a=1000.0):
    o = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    e = [(i, j) for i in range(6) for j in range(i + 1, 6) if abs(np.linalg.norm(o[i] - o[j]) - math.sqrt(2)) < 1e-9]
    n = np.ones(3) / math.sqrt(3)  # normal of face (0, 2, 4): turn it to +Z, so face (1, 3, 5) is the base
    v = np.cross(n, [0, 0, 1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    r = np.eye(3) + vx + vx @ vx / (1 + n[2])
    p = o @ r.T * a / math.sqrt(2)
    p[:, 2] -= p[:, 2].min()
    p[np.abs(p[:, 2]) < 1e-9, 2] = 0.0
    return Lattice(p, e)


def random_lattice(n=60, seed=3):
    rng = np.random.default_rng(seed)
    p = rng.random((n, 3)) * 1000.0
    return Lattice(p, np.array(sorted(cKDTree(p).query_pairs(330.0))))


def test_zero_gravity_moves_nothing_exactly(device):
    lat = random_lattice()
    r = dynamic_gravity_test(lat, device=device, gravity=0.0, iterations=200, return_positions=True)
    assert np.array_equal(r["positions"], lat.positions)
    assert np.all(r["strains"] == 0.0)
    assert r["max_displacement"] == 0.0 and r["centroid_displacement_norm"] == 0.0
    assert r["compressed"] == r["tensioned"] == 0 and r["unstrained"] == lat.n_edges
    assert r["compression_tension_ratio"] is None


def test_single_vertical_strut_compresses_to_gravity_over_k(device):
    g, length = 0.05, 500.0
    lat = Lattice([[10.0, 20.0, -100.0], [10.0, 20.0, -100.0 + length]], [[0, 1]])
    r = dynamic_gravity_test(lat, device=device, gravity=g, return_positions=True)
    # equilibrium of the top node: k * compression = g
    assert r["strains"][0] == pytest.approx(-g / K / length, rel=1e-9)
    assert (r["compressed"], r["tensioned"]) == (1, 0)
    assert r["max_abs_strain_pct"] == pytest.approx(100 * g / K / length, rel=1e-9)
    np.testing.assert_allclose(r["positions"][0], lat.positions[0], atol=0)  # bottom stays on the floor
    assert r["max_displacement"] == pytest.approx(g / K, rel=1e-9)
    assert r["centroid_displacement"] == pytest.approx([0.0, 0.0, -g / K / 2], abs=1e-9)
    assert r["residual_step"] < 1e-9 and r["floor_nodes"] == 1


def test_tetrahedron_on_its_base_legs_compressed_base_ring_in_tension(device):
    # the apex pushes the legs into compression; their outward thrust on a frictionless floor
    # is held only by the base triangle, so the base struts are in tension at a third of the leg force
    a, g = 1000.0, 0.1
    lat = tetrahedron(a)
    r = dynamic_gravity_test(lat, device=device, gravity=g, return_positions=True)
    legs = np.array([2, 4, 5])  # edges (0,3), (1,3), (2,3)
    base = np.array([0, 1, 3])
    assert np.all(r["strains"][legs] < 0) and np.all(r["strains"][base] > 0)
    assert (r["compressed"], r["tensioned"], r["compression_tension_ratio"]) == (3, 3, 1.0)
    cos_a = math.sqrt(2.0 / 3.0)  # leg against the vertical
    leg_force = g / (3 * cos_a)
    np.testing.assert_allclose(r["strains"][legs], -leg_force / (K * a), rtol=2e-3)
    np.testing.assert_allclose(r["strains"][base], leg_force / 3 / (K * a), rtol=2e-3)
    assert abs(r["centroid_displacement"][0]) < 1e-9 and abs(r["centroid_displacement"][1]) < 1e-9
    assert r["centroid_displacement"][2] < 0 and r["floor_nodes"] == 3


def test_octahedron_on_a_face_rings_in_tension(device):
    lat = octahedron_on_face()
    r = dynamic_gravity_test(lat, device=device, return_positions=True)
    z = lat.positions[:, 2]
    ring = np.isclose(z[lat.edges[:, 0]], z[lat.edges[:, 1]])
    assert ring.sum() == 6
    assert np.all(r["strains"][ring] > 0) and np.all(r["strains"][~ring] < 0)
    assert r["compression_tension_ratio"] == 1.0


def test_simple_cubic_only_verticals_compressed(device):
    lat = simple_cubic()
    g = default_gravity(lat)
    assert g == pytest.approx(1e-4 * 500.0)
    r = dynamic_gravity_test(lat, device=device)
    assert r["gravity"] == pytest.approx(g)
    assert (r["compressed"], r["tensioned"], r["unstrained"]) == (18, 0, 36)
    assert r["compression_tension_ratio"] is None
    # lower verticals carry two nodes, upper ones one: strains 24 g / L and 12 g / L
    assert r["max_abs_strain_pct"] == pytest.approx(100 * 2 * g / K / 500.0, rel=1e-6)
    assert r["mean_abs_strain_pct"] == pytest.approx(100 * (9 * 24 + 9 * 12) * g / 500.0 / 54, rel=1e-6)
    assert r["mean_displacement"] == pytest.approx((9 * 24 * g + 9 * 36 * g) / 27, rel=1e-6)
    assert r["centroid_displacement_norm"] == pytest.approx(r["mean_displacement"], rel=1e-9)


def test_unsupported_node_is_still_falling():
    lat = Lattice([[0, 0, 0], [500, 0, 0], [0, 0, 500.0]], [[0, 1]])
    r = dynamic_gravity_test(lat, gravity=0.1, iterations=300)
    assert r["max_displacement"] == pytest.approx(30.0)
    assert r["residual_step"] == pytest.approx(0.1)


def test_deterministic_on_cpu():
    lat = random_lattice(80, seed=7)
    a = dynamic_gravity_test(lat, device="cpu", return_positions=True)
    b = dynamic_gravity_test(lat, device="cpu", return_positions=True)
    assert np.array_equal(a.pop("positions"), b.pop("positions"))
    assert np.array_equal(a.pop("strains"), b.pop("strains"))
    assert a == b
    assert a["compressed"] + a["tensioned"] > 0


def test_empty_and_edge_free_lattices():
    r = dynamic_gravity_test(Lattice(np.zeros((0, 3)), np.zeros((0, 2))), iterations=5)
    assert r["mean_abs_strain_pct"] == 0.0 and r["gravity"] == 0.0
    r = dynamic_gravity_test(Lattice([[0, 0, 0], [0, 0, 1.0]], np.zeros((0, 2))), gravity=0.5, iterations=10)
    assert r["max_displacement"] == pytest.approx(1.0) and r["floor_nodes"] == 2
