"""Mechanisms at any size: the dense eigensolve and the iterative one agree, rigid-body motions removed."""

import numpy as np
import pytest
from lattices import grid, perturbed_fcc, with_hinged_flap, with_valence_two

from warp_lattice.analysis.mechanisms import QUOTIENT_TOL, RESIDUAL_TOL, find_mechanisms, rigid_motions
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.rigidity import rigidity_analysis, rigidity_matrix
from warp_lattice.lattice import Lattice


def test_rigid_motions_are_an_orthonormal_null_basis():
    lat = perturbed_fcc(3)
    t = rigid_motions(lat.positions)
    assert t.shape == (3 * lat.n_nodes, 6)
    assert np.allclose(t.T @ t, np.eye(6), atol=1e-12)
    assert np.abs(rigidity_matrix(lat) @ t).max() < 1e-9
    line = rigid_motions([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    assert line.shape == (9, 5)  # no rotation about the line itself


@pytest.mark.parametrize("method", ["dense", "lobpcg"])  # lobpcg: dense below 5 block vectors a column
def test_grid_has_21_mechanisms_orthogonal_to_rigid_motions(method):
    lat = grid(3)
    m = find_mechanisms(lat, method=method)
    assert (m.count, m.rank(27), m.trivial, m.exact) == (21, 54, 6, True)
    u, r = m.basis, rigidity_matrix(lat)
    assert np.allclose(u.T @ u, np.eye(21), atol=1e-8)
    assert np.abs(r @ u).max() < 1e-4 and np.abs(rigid_motions(lat.positions).T @ u).max() < 1e-8


@pytest.mark.parametrize("method", ["dense", "lobpcg"])
def test_a_hinged_flap_is_one_mechanism_that_moves_the_flap(method):
    lat, (a, b) = with_hinged_flap(perturbed_fcc(6))
    assert rigidity_analysis(perturbed_fcc(6), method="svd")["mechanisms"] == 0
    m = find_mechanisms(lat, method=method)
    assert m.count == 1 and m.exact and m.method == method
    motion = np.linalg.norm(m.basis.reshape(-1, 3), axis=1)
    assert set(np.argsort(motion)[-2:]) == {a, b}


def test_one_mechanism_hidden_among_thousands_of_struts_is_found_by_the_iterative_method():
    base = perturbed_fcc(9)  # 799 nodes, 4,008 struts
    lat, (node,) = with_valence_two(base, 1)
    assert lat.n_edges > 3000
    m = find_mechanisms(lat, method="lobpcg")
    assert m.count == 1 and m.exact and m.method == "lobpcg"
    assert np.argmax(np.linalg.norm(m.basis.reshape(-1, 3), axis=1)) == node
    assert m.next_value > 1e3 * m.tolerance  # the first non-zero eigenvalue, well clear of the threshold
    dense = rigidity_analysis(lat, method="gram")  # every eigenvalue of the dense Gram matrix
    assert dense["mechanisms"] == 1 and dense["rank"] == m.rank(lat.n_nodes)


def test_the_block_grows_past_many_mechanisms():
    lat = reference_lattice("scp", 1000.0, per_side=7)  # 343 nodes, 882 struts
    dense, it = find_mechanisms(lat, method="dense"), find_mechanisms(lat, method="lobpcg")
    assert dense.count == it.count == rigidity_analysis(lat, method="svd")["mechanisms"] > 140
    assert it.exact and it.method == "lobpcg"


def test_an_unconnected_lattice_and_a_bad_method():
    lat = Lattice(np.eye(3) * 10.0, np.zeros((0, 2)))
    assert find_mechanisms(lat).count == 9 - 6
    with pytest.raises(ValueError, match="unknown mechanism method"):
        find_mechanisms(lat, method="qr")


def test_the_multilevel_preconditioner_is_symmetric_positive_definite_over_several_levels():
    from warp_lattice.analysis import mechanisms

    lat, _ = with_valence_two(perturbed_fcc(6), 2)
    r = rigidity_matrix(lat)
    lmax = float(np.linalg.eigvalsh((r.T @ r).toarray())[-1])
    op = mechanisms.multilevel_preconditioner(lat, r, lmax, aggregate_nodes=4, level_ratio=3, coarse_direct=12)
    assert op.levels >= 3  # block Jacobi on two levels at least, the exact solve at the last
    m = op.matmat(np.eye(3 * lat.n_nodes))
    assert np.allclose(m, m.T, atol=1e-10 * np.abs(m).max())
    assert np.linalg.eigvalsh((m + m.T) / 2).min() > 0


def test_mechanisms_are_found_through_several_levels_as_the_dense_method_finds_them(monkeypatch):
    import functools

    from warp_lattice.analysis import mechanisms

    lat, planted = with_valence_two(perturbed_fcc(9), 3)
    deep = functools.partial(mechanisms.multilevel_preconditioner, aggregate_nodes=10, level_ratio=4, coarse_direct=60)
    monkeypatch.setattr(mechanisms, "multilevel_preconditioner", deep)
    m = find_mechanisms(lat, method="lobpcg")
    dense = find_mechanisms(lat, method="dense", dense_max_nodes=10_000)
    assert m.count == dense.count == 3 and m.exact
    moved = np.linalg.norm(m.basis.reshape(lat.n_nodes, 3, -1), axis=(1, 2))
    assert set(np.argsort(moved)[-3:]) == set(planted)
    # the same null space, within the bound residual / gap on the angle between them (the residual: at most
    # RESIDUAL_TOL, or sqrt(QUOTIENT_TOL) where the Ritz value settled the pair; over a gap of 3.5e-3 here)
    bound = max(RESIDUAL_TOL, QUOTIENT_TOL**0.5) / m.next_value
    assert np.abs(dense.basis - m.basis @ (m.basis.T @ dense.basis)).max() < bound
