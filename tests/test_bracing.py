"""Bracing: the fewest struts (one a mechanism), short ones, inside the envelope, and a rigid frame after."""

import numpy as np
import pytest
from lattices import grid, perturbed_fcc, with_hinged_flap, with_valence_two

from warp_lattice.analysis.bracing import _inside, brace
from warp_lattice.analysis.rigidity import rigidity_analysis
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import load_envelope
from warp_lattice.scene.registry import scenes_dir


def test_the_3x3x3_grid_is_braced_with_the_fewest_struts_any_bracing_needs():
    lat = grid(3)
    b = brace(lat)
    d = b.as_dict(500.0)
    assert (d["rank_before"], d["mechanisms_before"], d["needed"]) == (54, 21, 75)
    # each strut adds one row, so no bracing has fewer than 21; each chosen one was independent (projection > 0)
    assert d["added"] == 21 == d["mechanisms_before"] and np.all(b.projections > 1e-3)
    assert d["rank_after"] == 75 and d["rigid"] and d["mechanisms_after"] == 0
    assert rigidity_analysis(b.lattice, method="svd")["rank"] == 75  # the dense SVD agrees
    assert np.allclose(b.lengths, 500.0 * np.sqrt(2.0))  # the shortest that can: face diagonals
    assert b.lattice.n_edges == 75 and np.array_equal(b.lattice.edges[:54], lat.edges)
    assert not set(map(tuple, b.added.tolist())) & set(map(tuple, lat.edges.tolist()))


@pytest.mark.parametrize("method", ["dense", "lobpcg"])
def test_a_hinged_flap_gets_one_strut_from_the_flap(method):
    lat, flap = with_hinged_flap(perturbed_fcc(6))
    b = brace(lat, method=method)
    assert len(b.added) == 1 and set(b.added[0].tolist()) & set(flap)
    assert b.after["mechanisms"] == 0 and rigidity_analysis(b.lattice, method="svd")["mechanisms"] == 0


def test_planted_mechanisms_in_a_large_lattice_are_braced_one_strut_each():
    lat, nodes = with_valence_two(perturbed_fcc(9), 3)
    b = brace(lat, method="lobpcg")
    assert b.before["mechanisms"] == 3 and len(b.added) == 3 and b.after["mechanisms"] == 0
    assert b.before["method"] == b.after["method"] == "lobpcg"
    assert {int(i) for i in b.added.ravel()} & set(nodes) == set(nodes)
    assert b.lengths.max() <= 1.5 * lat.lengths().mean()
    assert rigidity_analysis(b.lattice, method="gram")["mechanisms"] == 0


def test_a_rigid_lattice_gets_nothing():
    lat = perturbed_fcc(4)
    b = brace(lat)
    assert len(b.added) == 0 and b.after == b.before and b.before["mechanisms"] == 0
    assert b.lattice is lat


def test_the_valence_band_is_kept_where_it_can_be_and_reported_where_it_cannot():
    lat = grid(3)
    b = brace(lat, valence_max=4)  # every grid node is at 3-6 already: the band cannot hold
    assert b.after["mechanisms"] == 0 and b.over_band
    v = b.lattice.valence()
    assert set(np.flatnonzero(v > 4)) <= set(b.over_band) | set(np.flatnonzero(lat.valence() > 4))
    assert brace(lat, valence_max=12).over_band == []


def test_no_brace_leaves_the_envelope(device):
    """Two nodes hung on a rigid octahedron in the corner of the L, one in the tower and one in the wing: the
    shortest brace, between them, would cross the inside edge; longer ones within the L are taken instead."""
    env = load_envelope(scenes_dir() / "meshes" / "lprism.obj")  # outside: x > -100 and z > -100
    octa = np.array([[-300.0, 0, -300]]) + 150.0 * np.vstack([np.eye(3), -np.eye(3)])
    p, q = [-120.0, 0, 150], [150.0, 0, -120]
    pos = np.vstack([octa, p, q])
    edges = [(i, j) for i in range(6) for j in range(i + 1, 6) if j != i + 3]
    edges += [(1, 6), (2, 6), (0, 7), (4, 7)]  # each hangs on two octahedron nodes: one mechanism each
    lat = Lattice(pos, edges, env)
    assert not _inside(pos, np.array([[6, 7]]), env, 1.0, device)[0]
    b = brace(lat, device=device)
    assert (b.before["mechanisms"], len(b.added), b.after["mechanisms"]) == (2, 2, 0)
    assert [6, 7] not in b.added.tolist() and _inside(pos, b.added, env, 1.0, device).all()
    assert b.radius > 1.5  # the radius grew past the one candidate within it
    assert rigidity_analysis(b.lattice, method="svd")["mechanisms"] == 0
    convex = Lattice(pos, edges)  # without the envelope the short one is taken
    assert [6, 7] in brace(convex).added.tolist()


def test_mechanisms_no_candidate_can_remove_are_reported():
    two = Lattice(np.vstack([grid(2).positions, grid(2).positions + [5000.0, 0, 0]]),
                  np.vstack([grid(2).edges, grid(2).edges + 8]))
    b = brace(two, max_radius=2.0)  # the two cubes are 8 struts apart: their relative motions stay
    assert b.after["mechanisms"] == 6 and b.unbraced == 6 and b.as_dict()["rigid"] is False
    assert len(b.added) == 2 * 6  # each cube alone braced (6 mechanisms each)


def test_the_summary_line_says_what_was_done():
    from warp_lattice.progress import bracing_line

    lat = grid(3)
    line = bracing_line({"braced": True, **brace(lat).as_dict(500.0)})
    assert line == "rank 54 -> 75 of 75 needed: 21 struts added for 21 mechanisms, 1.41-1.41 mean lengths [dense]"
    stuck = brace(Lattice(np.vstack([grid(2).positions, grid(2).positions + [5000.0, 0, 0]]),
                          np.vstack([grid(2).edges, grid(2).edges + 8])), max_radius=2.0)
    assert stuck.unbraced_reason == "none_independent"
    assert bracing_line({"braced": True, **stuck.as_dict()}).endswith(
        "6 mechanisms left: no strut between nodes within reach removes it (each lies in the span of the struts "
        "there) (candidates within 2 mean lengths)")


def test_a_flat_frame_with_every_pair_joined_is_reported_as_flat():
    """The 4-node population run of seed 4 ends with its nodes at four corners of the cube in one diagonal plane,
    all six pairs joined: rank 5 of 6, one flex out of the plane that no strut between its nodes can remove."""
    from warp_lattice.progress import bracing_line

    p = np.array([[500.0, 500, 500], [-500, -500, -500], [-500, -500, 500], [500, 500, -500]])
    flat = Lattice(p, np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]))
    b = brace(flat)
    assert (b.before["rank"], b.unbraced, len(b.added), b.unbraced_reason) == (5, 1, 0, "all_joined")
    assert b.as_dict()["unbraced_reason"] == "all_joined" and not b.as_dict()["rigid"]
    assert "a frame flat or straight there flexes out of its plane" in bracing_line({"braced": True, **b.as_dict()})
    lifted = Lattice(p + [[0, 0, 0], [0, 0, 0], [0, 0, 0], [100.0, -100.0, 0]], flat.edges)  # off the plane: rigid
    assert brace(lifted).unbraced == 0
