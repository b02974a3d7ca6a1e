"""Geometry (lengths, node spacing) and topology (valence, Laman) measurements."""

import numpy as np
import pytest

from warp_lattice.analysis.basic import basic_measurements
from warp_lattice.analysis.geometry import geometry_measurements, length_histogram, nearest_neighbour_distances
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.topology import topology_measurements
from warp_lattice.lattice import Lattice


def test_lengths_mean_and_deviation():
    lat = Lattice([[0, 0, 0], [1, 0, 0], [1, 3, 0]], [[0, 1], [1, 2]])  # lengths 1 and 3
    g = geometry_measurements(lat, bins=4)
    assert (g["nodes"], g["springs"]) == (3, 2)
    assert g["mean_length"] == 2.0 and g["mean_abs_deviation"] == 1.0 and g["mean_abs_deviation_pct"] == 50.0
    assert (g["min_length"], g["max_length"]) == (1.0, 3.0)
    assert g["length_histogram"]["counts"] == [1, 0, 0, 1]
    assert g["length_histogram"]["edges"] == [1.0, 1.5, 2.0, 2.5, 3.0]


def test_nearest_neighbour_distances():
    lat = Lattice([[0, 0, 0], [1, 0, 0], [3, 0, 0]], np.zeros((0, 2)))
    np.testing.assert_allclose(nearest_neighbour_distances(lat.positions), [1, 1, 2])
    nn = geometry_measurements(lat)["nearest_neighbour"]
    assert nn["min"] == 1.0 and nn["max"] == 2.0 and nn["mean"] == pytest.approx(4 / 3)
    assert nn["mean_abs_deviation"] == pytest.approx(np.mean(np.abs([1, 1, 2] - np.float64(4 / 3))))
    assert geometry_measurements(lat)["mean_length"] is None  # no struts


def test_equal_lengths_histogram_has_one_full_bin():
    h = length_histogram(np.full(5, 2.0), bins=5)
    assert sum(h["counts"]) == 5 and max(h["counts"]) == 5 and h["edges"][0] < 2.0 < h["edges"][-1]


def test_agrees_with_basic_measurements():
    lat = reference_lattice("hcp", 1000, target_nodes=64)
    lat = Lattice(lat.positions + np.random.default_rng(0).normal(0, 5, lat.positions.shape), lat.edges)
    g, t, b = geometry_measurements(lat), topology_measurements(lat), basic_measurements(lat)
    assert g["mean_length"] == pytest.approx(b["mean_length"])
    assert g["mean_abs_deviation_pct"] == pytest.approx(b["mean_abs_deviation_pct"])
    for key in ("laman", "laman_excess", "average_valence", "min_valence", "max_valence", "valence_histogram"):
        assert t[key] == b[key]


def test_topology_counts():
    # a star of 4 leaves around node 0, a dangling pair, an isolated node
    pos = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [5, 0, 0], [6, 0, 0], [9, 9, 9]], float)
    lat = Lattice(pos, [[0, 1], [0, 2], [0, 3], [0, 4], [5, 6]])
    t = topology_measurements(lat)
    assert t["valence_histogram"] == [1, 6, 0, 0, 1]
    assert t["valence_fractions"] == pytest.approx([1 / 8, 6 / 8, 0, 0, 1 / 8])
    assert t["average_valence"] == 10 / 8
    assert (t["laman"], t["laman_excess"]) == (18, 5 - 18)
    assert (t["isolated"], t["under_connected"], t["over_connected"]) == (1, 7, 0)
    assert t["components"] == 3


def test_scp_topology():
    t = topology_measurements(reference_lattice("scp", 1.0, per_side=3))
    assert t["valence_histogram"] == [0, 0, 0, 8, 12, 6, 1]
    assert (t["laman"], t["laman_excess"], t["components"]) == (75, 54 - 75, 1)
