"""Helpers shared by the tests that compare whole runs."""

import numpy as np

from warp_lattice import load_scene


def cube(n=30, iterations=3000, every=250, **simulation):
    """The built-in cube with ``n`` nodes, at most ``iterations`` iterations, a log row every ``every``."""
    return load_scene("cube").replace(simulation={"nodes": n, "max_iterations": iterations, **simulation},
                                      output={"every": every})


def same_result(a, b):
    """Two results are the same run: iterations, phase, rules, log, and every state's positions and springs."""
    assert a.iterations == b.iterations and a.phase == b.phase and a.counters == b.counters
    assert np.array_equal(a.final.lattice.positions, b.final.lattice.positions)
    assert np.array_equal(a.final.lattice.edges, b.final.lattice.edges)
    assert a.log == b.log and sorted(a.states) == sorted(b.states)
    for name in a.states:
        assert np.array_equal(a.states[name].lattice.positions, b.states[name].lattice.positions)
        assert np.array_equal(a.states[name].lattice.edges, b.states[name].lattice.edges)
