"""Infinitesimal rigidity: rank of the rigidity matrix against 3N - 6."""

import itertools

import numpy as np
import pytest

from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.rigidity import rigidity_analysis, rigidity_matrix, trivial_motions
from warp_lattice.lattice import Lattice

METHODS = ["svd", "gram", "sparse"]


def octahedron():
    pos = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    edges = [(i, j) for i, j in itertools.combinations(range(6), 2) if i // 2 != j // 2]  # all but opposite pairs
    return Lattice(pos, edges)


def cube_frame():
    pos = np.array(list(itertools.product([0.0, 1.0], repeat=3)))
    edges = [(i, j) for i, j in itertools.combinations(range(8), 2) if np.abs(pos[i] - pos[j]).sum() == 1]
    return Lattice(pos, edges)


def tetrahedron():
    pos = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    return Lattice(pos, list(itertools.combinations(range(4), 2)))


@pytest.mark.parametrize("method", METHODS)
def test_octahedron_is_rigid(method):
    lat = octahedron()
    assert lat.n_edges == 12
    r = rigidity_analysis(lat, method=method)
    assert (r["rank"], r["laman"], r["dof"], r["mechanisms"], r["self_stresses"]) == (12, 12, 0, 0, 0)
    assert r["rigid"] and r["exact"] and r["method"] == method


@pytest.mark.parametrize("method", METHODS)
def test_cube_frame_has_six_mechanisms(method):
    r = rigidity_analysis(cube_frame(), method=method)
    assert (r["rank"], r["laman"], r["mechanisms"], r["dof"]) == (12, 18, 6, 6)
    assert not r["rigid"]


@pytest.mark.parametrize("method", METHODS)
def test_tetrahedron_is_rigid(method):
    r = rigidity_analysis(tetrahedron(), method=method)
    assert (r["rank"], r["mechanisms"]) == (6, 0) and r["rigid"]


def test_rigid_motions_are_in_the_null_space():
    lat = reference_lattice("fcc", 1.0, per_side=3)
    r = rigidity_matrix(lat)
    assert r.shape == (lat.n_edges, 3 * lat.n_nodes)
    p = lat.positions
    translation = np.tile([0.3, -1.0, 2.0], lat.n_nodes)
    rotation = np.cross([0.2, 0.5, -1.0], p).ravel()
    assert np.abs(r @ translation).max() < 1e-12 and np.abs(r @ rotation).max() < 1e-12
    stretch = p.ravel()  # uniform dilation lengthens every strut
    assert np.all(r @ stretch > 0)


def test_trivial_motions():
    assert trivial_motions(np.zeros((0, 3))) == 0
    assert trivial_motions([[1.0, 2.0, 3.0]]) == 3
    assert trivial_motions([[0, 0, 0], [1, 1, 1], [2, 2, 2]]) == 5
    assert trivial_motions([[0, 0, 0], [1, 0, 0], [0, 1, 0]]) == 6
    chain = Lattice([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1], [1, 2]])
    r = rigidity_analysis(chain)  # 9 - 5 - 2 = 2 mechanisms (the middle node's sideways moves)
    assert (r["trivial"], r["rank"], r["mechanisms"]) == (5, 2, 2)


@pytest.mark.parametrize("kind,per_side", [("scp", 4), ("fcc", 5), ("hcp", 4)])
def test_methods_agree_on_references(kind, per_side):
    lat = reference_lattice(kind, 1000, per_side=per_side)
    results = [rigidity_analysis(lat, method=m) for m in METHODS]
    assert len({r["rank"] for r in results}) == 1
    if kind == "scp":  # a grid of squares: one mechanism per missing diagonal, E independent
        assert results[0]["rank"] == lat.n_edges and results[0]["mechanisms"] == 3 * lat.n_nodes - 6 - lat.n_edges
    else:
        assert all(r["rigid"] for r in results)
        assert results[0]["self_stresses"] == lat.n_edges - (3 * lat.n_nodes - 6)
    for r in results:
        assert r["smallest_nonzero_rel"] > 1e-3  # a clear gap
        assert r["largest_zero_rel"] is None or r["largest_zero_rel"] < 1e-6


def test_auto_switches_to_lobpcg():
    lat = reference_lattice("fcc", 1000, per_side=5)
    r = rigidity_analysis(lat, svd_max_nodes=10, dense_max_nodes=20)
    assert r["method"] == "lobpcg" and r["rigid"]
    assert rigidity_analysis(lat, method="sparse")["rank"] == r["rank"]
    assert rigidity_analysis(lat, svd_max_nodes=10)["method"] == "gram"


def test_degenerate_inputs():
    assert rigidity_analysis(Lattice(np.zeros((0, 3)), np.zeros((0, 2))))["rank"] == 0
    r = rigidity_analysis(Lattice([[0, 0, 0], [1, 0, 0], [5, 5, 5]], np.zeros((0, 2))))
    assert (r["rank"], r["mechanisms"]) == (0, 3)
    with pytest.raises(ValueError):
        rigidity_analysis(octahedron(), method="qr")


def test_lobpcg_agrees_with_the_svd_on_a_lattice_with_mechanisms():
    lat = reference_lattice("scp", 1000, per_side=7)  # 343 nodes, 147 mechanisms
    svd, it = rigidity_analysis(lat, method="svd"), rigidity_analysis(lat, method="lobpcg")
    assert it["method"] == "lobpcg" and it["exact"] and it["tolerance"] == 1e-8
    assert (it["rank"], it["mechanisms"], it["self_stresses"]) == (svd["rank"], svd["mechanisms"], svd["self_stresses"])
    assert it["largest_zero_rel"] < 1e-4 < it["smallest_nonzero_rel"]
