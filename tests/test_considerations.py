"""Angles at nodes, near-crossing struts and conformance to the envelope."""

import numpy as np
import pytest
import trimesh

from warp_lattice.analysis.considerations import (
    angle_measurements,
    conformance,
    node_angles,
    sample_surface,
    segment_distances,
    strut_clearance,
)
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import primitive_envelope


def _seg(*rows):
    return [np.array([r], float) for r in rows]


def test_skew_segments_at_known_distance():
    # the x-axis segment and a y-parallel segment at z = 1 above its middle
    assert segment_distances(*_seg([0, 0, 0], [1, 0, 0], [0.5, -1, 1], [0.5, 1, 1]))[0] == pytest.approx(1.0)
    # the same, shifted past the end of the first: closest point is its end (1, 0, 0)
    assert segment_distances(*_seg([0, 0, 0], [1, 0, 0], [3, -1, 1], [3, 1, 1]))[0] == pytest.approx(np.sqrt(5))
    # crossing segments
    assert segment_distances(*_seg([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]))[0] == pytest.approx(0.0)
    # parallel, overlapping and end to end
    assert segment_distances(*_seg([0, 0, 0], [2, 0, 0], [1, 0, 2], [3, 0, 2]))[0] == pytest.approx(2.0)
    assert segment_distances(*_seg([0, 0, 0], [1, 0, 0], [3, 0, 0], [4, 0, 0]))[0] == pytest.approx(2.0)
    # a zero-length segment is a point
    assert segment_distances(*_seg([0, 0, 0], [2, 0, 0], [1, 3, 4], [1, 3, 4]))[0] == pytest.approx(5.0)
    assert segment_distances(*_seg([1, 3, 4], [1, 3, 4], [0, 0, 0], [2, 0, 0]))[0] == pytest.approx(5.0)


def test_segment_distances_match_brute_force():
    rng = np.random.default_rng(3)
    p1, q1, p2, q2 = (rng.normal(size=(200, 3)) for _ in range(4))
    got = segment_distances(p1, q1, p2, q2)
    s = np.linspace(0, 1, 801)
    d2 = q2 - p2
    brute = np.empty(200)
    for k in range(200):
        a = p1[k] + s[:, None] * (q1[k] - p1[k])  # points along segment 1; exact projection on segment 2
        t = np.clip((a - p2[k]) @ d2[k] / (d2[k] @ d2[k]), 0, 1)
        brute[k] = np.linalg.norm(a - (p2[k] + t[:, None] * d2[k]), axis=1).min()
    assert np.all(got <= brute + 1e-12)
    np.testing.assert_allclose(got, brute, atol=2e-3)


def test_strut_clearance_skips_adjacent_struts():
    pos = [[0, 0, 0], [1, 0, 0], [0.5, -1, 1], [0.5, 1, 1], [0, 0, 0.02]]
    lat = Lattice(pos, [[0, 1], [2, 3], [1, 4]])  # struts 0 and 2 share node 1, nearly parallel
    c = strut_clearance(lat, tolerance=0.995)
    assert c["min_distance"] == pytest.approx(np.linalg.norm(np.cross([1, 0, -0.02], [-0.5, 0, 1])) / np.hypot(1, 0.02))
    assert c["closest_pair"] == [1, 2] and c["pairs_below_tolerance"] == 1 and c["candidate_pairs"] == 2
    assert c["exact"]
    c = strut_clearance(Lattice(pos[:4], [[0, 1], [2, 3]]), tolerance=1.5)
    assert c["min_distance"] == pytest.approx(1.0) and c["closest_pair"] == [0, 1] and c["pairs_below_tolerance"] == 1
    star = Lattice([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1], [0, 2], [0, 3]])
    assert strut_clearance(star)["min_distance"] is None


def test_strut_clearance_of_references():
    scp = strut_clearance(reference_lattice("scp", 1000, per_side=4))
    assert scp["min_distance"] == pytest.approx(1000 / 3) and scp["pairs_below_tolerance"] == 0 and scp["exact"]
    fcc = strut_clearance(reference_lattice("fcc", 1000, per_side=4))
    assert fcc["min_distance_rel"] == pytest.approx(1 / np.sqrt(2))  # opposite edges of a tetrahedron
    assert fcc["tolerance"] == pytest.approx(0.05 * 1000 / 3)


def test_angles_of_a_known_star():
    diag = np.array([1, 1, 0]) / np.sqrt(2)
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], diag])
    lat = Lattice(pos, [[0, 1], [0, 2], [0, 3], [0, 4]])
    nodes, angles, smallest = node_angles(lat)
    assert np.all(nodes == 0) and len(angles) == 6
    np.testing.assert_allclose(np.sort(angles), [45, 45, 90, 90, 90, 90])
    assert smallest[0] == pytest.approx(45) and np.all(np.isnan(smallest[1:]))
    a = angle_measurements(lat, threshold_deg=50)
    assert a["min"] == pytest.approx(45) and a["mean"] == pytest.approx(75) and a["below_threshold"] == 2
    assert a["min_node"] == 0 and a["pairs"] == 6


def test_angles_of_references():
    assert angle_measurements(reference_lattice("scp", 1.0, per_side=3))["min"] == pytest.approx(90)
    a = angle_measurements(reference_lattice("fcc", 1.0, per_side=4))
    assert a["min"] == pytest.approx(60) and a["below_threshold"] == 0


def test_surface_samples_lie_on_the_box():
    env = primitive_envelope("box", 2.0)
    pts = sample_surface(env, 5000, seed=1)
    assert np.allclose(np.abs(pts).max(axis=1), 1.0)
    assert np.array_equal(pts, sample_surface(env, 5000, seed=1))
    # area-weighted: each of the 6 faces gets about a sixth
    face = np.argmax(np.abs(pts), axis=1) * 2 + (pts[np.arange(5000), np.argmax(np.abs(pts), axis=1)] > 0)
    assert np.bincount(face, minlength=6).min() > 5000 / 6 * 0.85


def test_conformance_of_nodes_on_a_sphere():
    env = primitive_envelope("sphere", 2.0)  # radius 1
    nodes = trimesh.creation.icosphere(subdivisions=3, radius=1.0).vertices  # on the surface, spacing ~0.1
    lat = Lattice(nodes, np.zeros((0, 2)), env)
    c = conformance(lat, l0=0.1, samples=4000)
    assert c["available"] and c["max_distance"] < 0.1 and c["mean_distance"] < 0.06
    assert c["fraction_within"] == 1.0 and c["reference"] == "l0"
    centre = conformance(Lattice([[0.0, 0, 0]], np.zeros((0, 2))), env, l0=0.5, samples=2000)
    assert 0.98 < centre["mean_distance"] <= centre["max_distance"] <= 1.0 + 1e-9
    assert centre["fraction_within"] == 0.0
    assert centre["mean_distance_rel"] == pytest.approx(2 * centre["mean_distance"])


def test_conformance_without_envelope_and_default_reference():
    assert conformance(Lattice([[0.0, 0, 0]], np.zeros((0, 2)))) == {"available": False, "reason": "no envelope"}
    c = conformance(reference_lattice("scp", 1000, per_side=3), samples=2000)
    assert c["reference"] == "mean_length" and c["reference_length"] == 500.0
    assert c["fraction_within"] == 1.0 and c["max_distance"] <= 250 * np.sqrt(2) + 1e-6
