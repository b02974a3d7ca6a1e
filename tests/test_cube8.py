"""8 nodes in the cube converge to the cube itself (thesis Appendix I.9)."""

import numpy as np

from warp_lattice import load_scene, simulate


def test_eight_nodes_become_the_cube():
    result = simulate(load_scene("cube").replace(simulation={"nodes": 8, "seed": 1}, output={"every": 5000}), "cpu")
    assert result.converged and result.compressions == 3
    for name in ("before_compression", "after_compression"):
        lat = result.states[name].lattice
        assert lat.n_edges == 12
        assert (lat.valence() == 3).all()
        corners = np.abs(lat.positions)
        np.testing.assert_allclose(corners, 500.0, atol=2.0)
        np.testing.assert_allclose(lat.lengths(), 1000.0, atol=4.0)


def test_the_cube_ends_braced_and_brace_false_keeps_it_as_made():
    """The 8-node cube (12 struts, 6 mechanisms) ends as a rigid frame of 18; with brace = false it stays the cube,
    its mechanisms counted."""
    scene = load_scene("cube").replace(simulation={"nodes": 8, "seed": 1}, output={"every": 5000})
    braced = simulate(scene, "cpu", handle_signals=False)
    b = braced.bracing
    assert (b["braced"], b["rank_before"], b["rank_after"], b["needed"], b["added"]) == (True, 12, 18, 18, 6)
    assert b["rigid"] and braced.braced.lattice.n_edges == 18 and braced.final.lattice.n_edges == 12
    np.testing.assert_allclose(b["lengths"], 1000.0 * np.sqrt(2.0), rtol=1e-2)  # face diagonals
    kept = simulate(scene.replace(structure={"brace": False}), "cpu", handle_signals=False)
    k = kept.bracing
    assert kept.braced is None and (k["braced"], k["rank_before"], k["mechanisms_before"], k["rigid"]) == (
        False, 12, 6, False)
    np.testing.assert_array_equal(kept.final.lattice.edges, braced.final.lattice.edges)


def test_rigidity_check_false_skips_the_check_and_the_bracing(tmp_path, capsys):
    """structure.rigidity_check = false (`run --brace skip`): no rank, no bracing, the same lattice; the summary says
    it was not checked and the report's bracing is null."""
    import json

    from warp_lattice.cli import main

    scene = load_scene("cube").replace(simulation={"nodes": 8, "seed": 1}, output={"every": 5000})
    checked = simulate(scene, "cpu", handle_signals=False)
    skipped = simulate(scene.replace(structure={"rigidity_check": False}), "cpu", handle_signals=False)
    assert skipped.converged and skipped.bracing is None and skipped.braced is None
    np.testing.assert_array_equal(skipped.final.lattice.edges, checked.final.lattice.edges)
    report = tmp_path / "r.json"
    assert main(["run", "cube", "--nodes", "8", "--brace", "skip", "--report", str(report)]) == 0
    assert "not checked (structure.rigidity_check = false)" in capsys.readouterr().out
    data = json.loads(report.read_text())
    assert data["bracing"] is None and data["parameters"]["structure"]["rigidity_check"] is False
