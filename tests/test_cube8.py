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
