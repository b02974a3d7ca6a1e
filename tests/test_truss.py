"""The linear-elastic pin-jointed truss solve against closed forms and hand calculations."""

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from warp_lattice.analysis.truss import (
    STEEL_DENSITY,
    STEEL_E,
    TUBE_AREA,
    assemble_stiffness,
    solve_pin_jointed,
    solve_truss,
    tube_area,
)
from warp_lattice.lattice import Lattice

EA = 210e9 * 1e-4


def tetrahedron(a=1000.0):
    r3 = math.sqrt(3)
    p = np.array([[0, 0, 0], [a, 0, 0], [a / 2, a * r3 / 2, 0], [a / 2, a * r3 / 6, a * math.sqrt(2 / 3)]])
    return Lattice(p, [(i, j) for i in range(4) for j in range(i + 1, 4)])


def cube_frame(side=1000.0):
    c = np.array(list(itertools.product([0.0, side], repeat=3)))
    return Lattice(c, np.array(sorted(cKDTree(c).query_pairs(side * 1.001))))


def octet(m, side=1000.0):
    a = side / m
    p = np.array([q for q in itertools.product(range(2 * m + 1), repeat=3) if sum(q) % 2 == 0], float) * a / 2
    return Lattice(p, np.array(sorted(cKDTree(p).query_pairs(a / math.sqrt(2) * 1.001))))


def test_tube_area():
    assert TUBE_AREA == pytest.approx(math.pi / 4 * (48.3**2 - 41.9**2) * 1e-6)
    assert TUBE_AREA == pytest.approx(4.534e-4, rel=1e-3)
    assert tube_area(2.0, 1.0) == pytest.approx(math.pi)


@pytest.mark.parametrize("theta_deg", [30.0, 45.0, 60.0])
def test_symmetric_two_bar_matches_closed_form(theta_deg):
    th, length, p = math.radians(theta_deg), 2.0, 1000.0
    x = np.array([[-length * math.cos(th), 0, 0], [length * math.cos(th), 0, 0], [0, 0, length * math.sin(th)]])
    fixed = np.zeros((3, 3), bool)
    fixed[:2] = True
    fixed[2, 1] = True  # a planar truss: hold the apex in its plane
    f = np.zeros((3, 3))
    f[2, 2] = -p
    r = solve_pin_jointed(x, [[0, 2], [1, 2]], fixed, {"p": f}, ea=EA)
    assert not r["mechanism"] and r["zero_energy_modes"] == 0
    u = r["p"]["displacements"]
    assert u[2, 2] == pytest.approx(-p * length / (2 * EA * math.sin(th) ** 2), rel=1e-10)
    assert abs(u[2, 0]) < 1e-15 and np.all(u[:2] == 0)
    np.testing.assert_allclose(r["p"]["axial_forces"], -p / (2 * math.sin(th)), rtol=1e-10)  # compression
    np.testing.assert_allclose(r["p"]["reactions"].sum(axis=0), [0, 0, p], atol=1e-9)


def _apex_by_hand(x, apex, legs, ea, load):
    """Independent: the apex's 3x3 stiffness summed leg by leg, solved with NumPy."""
    k = np.zeros((3, 3))
    units, lengths = [], []
    for b in legs:
        d = x[apex] - x[b]
        length = np.linalg.norm(d)
        u = d / length
        k += ea / length * np.outer(u, u)
        units.append(u)
        lengths.append(length)
    disp = np.linalg.solve(k, load)
    forces = [ea / length * (u @ disp) for u, length in zip(units, lengths, strict=True)]
    return disp, np.array(forces)


@pytest.mark.parametrize("load", [[0, 0, -5000.0], [3000.0, 0, 0], [1000.0, -2000.0, -500.0]])
def test_tetrahedron_with_pinned_base_matches_hand_calculation(load):
    lat = tetrahedron(1000.0)
    x = lat.positions * 0.001
    fixed = np.zeros((4, 3), bool)
    fixed[:3] = True
    f = np.zeros((4, 3))
    f[3] = load
    r = solve_pin_jointed(x, lat.edges, fixed, {"p": f}, ea=EA)
    disp, forces = _apex_by_hand(x, 3, [0, 1, 2], EA, np.array(load))
    np.testing.assert_allclose(r["p"]["displacements"][3], disp, rtol=1e-10, atol=1e-18)
    legs = [2, 4, 5]  # edges (0,3), (1,3), (2,3)
    np.testing.assert_allclose(r["p"]["axial_forces"][legs], forces, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r["p"]["axial_forces"][[0, 1, 3]], 0.0, atol=1e-9)  # base between supports
    if load == [0, 0, -5000.0]:  # closed form: each leg carries P / (3 cos a), cos a = sqrt(2/3)
        np.testing.assert_allclose(forces, -5000.0 / (3 * math.sqrt(2 / 3)), rtol=1e-10)


def test_solve_truss_tetrahedron_self_weight_and_lateral():
    lat = tetrahedron(1000.0)
    r = solve_truss(lat)
    assert r["supports"] == 3 and r["free_dofs"] == 3 and not r["mechanism"]
    weight = STEEL_DENSITY * TUBE_AREA * 9.81 * 6 * 1.0
    assert r["total_weight_n"] == pytest.approx(weight)
    assert r["lateral_total_n"] == pytest.approx(weight)
    sw = r["self_weight"]
    # the apex carries half of each of its three legs; the legs are compressed alike
    p = 3 * 0.5 * STEEL_DENSITY * TUBE_AREA * 9.81 * 1.0
    np.testing.assert_allclose(sw["axial_forces"][[2, 4, 5]], -p / (3 * math.sqrt(2 / 3)), rtol=1e-9)
    assert (sw["compression"], sw["tension"]) == (3, 0)
    assert sw["max_abs_stress_mpa"] == pytest.approx(p / (3 * math.sqrt(2 / 3)) / TUBE_AREA / 1e6, rel=1e-9)
    assert sw["compliance_j"] > 0 and sw["residual"] < 1e-10
    disp, _ = _apex_by_hand(lat.positions * 0.001, 3, [0, 1, 2], STEEL_E * TUBE_AREA, np.array([0, 0, -p]))
    assert sw["max_displacement_m"] == pytest.approx(np.linalg.norm(disp), rel=1e-9)
    assert sw["mean_displacement_m"] == pytest.approx(np.linalg.norm(disp) / 4, rel=1e-9)
    lat_case = r["lateral"]
    # +X on the apex: the leg in the plane x = a/2 is perpendicular to it and carries nothing
    assert (lat_case["tension"], lat_case["compression"]) == (1, 1)
    assert lat_case["max_tension_n"] == pytest.approx(lat_case["max_compression_n"], rel=1e-9)


def test_standing_bar_in_compression_and_hanging_bar_in_tension():
    fixed = np.array([[True, True, True], [True, True, False]])  # top node guided vertically
    f = np.array([[0, 0, 0], [0, 0, -100.0]])
    standing = solve_pin_jointed(np.array([[0, 0, 0], [0, 0, 1.0]]), [[0, 1]], fixed, {"g": f}, ea=EA)
    assert standing["g"]["axial_forces"][0] == pytest.approx(-100.0)
    assert standing["g"]["displacements"][1, 2] == pytest.approx(-100.0 / EA)
    hanging = solve_pin_jointed(np.array([[0, 0, 1.0], [0, 0, 0]]), [[0, 1]], fixed, {"g": f}, ea=EA)
    assert hanging["g"]["axial_forces"][0] == pytest.approx(100.0)
    assert hanging["g"]["displacements"][1, 2] == pytest.approx(-100.0 / EA)


@pytest.mark.parametrize("dense_limit", [1500, 0])
def test_cube_frame_on_four_floor_nodes_is_a_mechanism(dense_limit):
    r = solve_truss(cube_frame(), dense_limit=dense_limit)
    assert r["mechanism"] is True and r["supports"] == 4
    if dense_limit:
        assert r["zero_energy_modes"] == 4  # 12 free DOFs, 8 struts, no self-stress
    for case in ("self_weight", "lateral"):
        assert r[case]["mechanism"] is True
        assert r[case]["max_displacement_m"] is None and r[case]["axial_forces"] is None


def test_simple_cubic_is_a_mechanism_with_twelve_modes():
    g = np.linspace(0.0, 1000.0, 3)
    p = np.array(list(itertools.product(g, g, g)))
    r = solve_truss(Lattice(p, np.array(sorted(cKDTree(p).query_pairs(501.0)))))
    assert r["mechanism"] and r["zero_energy_modes"] == 12 and r["supports"] == 9


def test_octet_is_rigid_and_both_factorisation_paths_agree():
    lat = octet(2)
    a = solve_truss(lat)
    b = solve_truss(lat, dense_limit=0)
    assert not a["mechanism"] and not b["mechanism"] and a["zero_energy_modes"] == 0
    for case in ("self_weight", "lateral"):
        np.testing.assert_allclose(a[case]["axial_forces"], b[case]["axial_forces"], rtol=1e-9, atol=1e-9)
        assert a[case]["residual"] < 1e-10
    sw = a["self_weight"]
    assert sw["tension"] + sw["compression"] > 0 and sw["max_displacement_m"] > 0
    # linear: twice the lateral load gives twice the displacement
    c = solve_truss(lat, lateral_load=2.0)
    assert c["lateral"]["max_displacement_m"] == pytest.approx(2 * a["lateral"]["max_displacement_m"], rel=1e-9)


def test_global_stiffness_is_symmetric_with_rigid_body_null_space():
    lat = octet(1)
    k = assemble_stiffness(lat.positions * 0.001, lat.edges, EA)
    assert abs(k - k.T).max() < 1e-6 * abs(k).max()
    n = lat.n_nodes
    for axis in range(3):
        t = np.zeros((n, 3))
        t[:, axis] = 1.0
        assert np.abs(k @ t.ravel()).max() < 1e-6 * abs(k).max()
    rot = np.cross([0, 0, 1.0], lat.positions * 0.001).ravel()  # infinitesimal rotation about Z
    assert np.abs(k @ rot).max() < 1e-6 * abs(k).max()


def test_supports_grow_to_a_triangle_when_the_floor_holds_one_node():
    from warp_lattice.analysis.truss import floor_supports

    # a tetrahedron standing on a vertex: one node on the floor; the next lowest three complete a triangle
    v = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 50.0], [0.0, 100.0, 60.0], [0.0, 0.0, 200.0], [100.0, 100.0, 70.0]])
    e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3], [1, 4], [2, 4], [3, 4]])
    sup = floor_supports(Lattice(v, e))
    assert sup.tolist() == [True, True, True, False, False]


def test_zero_length_strut_adds_nothing_and_is_counted():
    """Two nodes stopped on one point (a corner of the pad and two walls): their strut has no axis."""
    lat = tetrahedron(1000.0)
    p = np.vstack([lat.positions, lat.positions[3]])  # node 4 on the apex
    edges = np.vstack([lat.edges, [[3, 4], [0, 4], [1, 4], [2, 4]]])
    r = solve_truss(Lattice(p, edges))
    assert r["zero_length_struts"] == 1 and not r["mechanism"]
    sw = r["self_weight"]
    assert np.all(np.isfinite(sw["axial_forces"])) and sw["axial_forces"][lat.n_edges] == 0.0
    assert sw["residual"] < 1e-9
    k = assemble_stiffness(p * 1e-3, edges, EA)
    assert np.all(np.isfinite(k.toarray()))
