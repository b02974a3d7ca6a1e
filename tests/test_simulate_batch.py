"""simulate_batch: each world's complete run equals simulate of its scene (states, log, counters, iterations)."""

import numpy as np
import pytest

from warp_lattice.errors import ParamError
from warp_lattice.scene import load_scene
from warp_lattice.simulate import simulate
from warp_lattice.simulate_batch import simulate_batch


def _scenes():
    cube = load_scene("cube")
    return [cube.replace(simulation={"nodes": 12, "seed": 1}, compression={"count": 1}),
            cube.replace(simulation={"nodes": 30, "seed": 2}, compression={"count": 1}),
            load_scene("tetrahedron").replace(simulation={"nodes": 20, "seed": 4, "max_iterations": 4000})]


def test_batched_runs_equal_single_runs(device):
    scenes = _scenes()
    ended = []
    batch = simulate_batch(scenes, device, on_result=lambda w, r: ended.append((w, r.iterations)),
                           handle_signals=False)
    assert sorted(w for w, _ in ended) == [0, 1, 2]
    assert [it for _, it in ended] == sorted(it for _, it in ended)  # reported as each world ends
    for scene, b in zip(scenes, batch, strict=True):
        a = simulate(scene, device, handle_signals=False)
        assert (a.iterations, a.converged, a.phase, a.compressions) == (b.iterations, b.converged, b.phase,
                                                                         b.compressions)
        assert a.counters == b.counters
        assert a.states.keys() == b.states.keys()
        for name, sa in a.states.items():
            sb = b.states[name]
            assert sa.iteration == sb.iteration and sa.l0 == sb.l0 and sa.phase == sb.phase
            assert np.array_equal(sa.lattice.positions, sb.lattice.positions)
            assert np.array_equal(sa.lattice.edges, sb.lattice.edges)
        assert a.log == b.log
        assert np.array_equal(a.final.lattice.positions, b.final.lattice.positions)
    assert batch[0].converged and batch[1].converged
    assert not batch[2].converged and batch[2].iterations == 4000 and batch[2].phase == "grow"


def test_batch_rejects_what_it_cannot_run():
    with pytest.raises(ParamError, match="at least one scene"):
        simulate_batch([], "cpu")
    cube = load_scene("cube").replace(simulation={"nodes": 10})
    with pytest.raises(ParamError, match="gather pass"):
        simulate_batch([cube, cube.replace(simulation={"force_pass": "scatter"})], "cpu")
    with pytest.raises(ParamError, match="verlet_skin"):
        simulate_batch([cube, cube.replace(simulation={"verlet_skin": 0.5})], "cpu")
