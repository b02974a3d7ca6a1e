"""simulate_batch: each world's complete run equals simulate of its scene (states, log, counters, iterations)."""

import numpy as np
import pytest

from warp_lattice.engine.simulate import simulate
from warp_lattice.engine.simulate_batch import simulate_batch
from warp_lattice.errors import ParamError
from warp_lattice.scene.registry import load_scene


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
        assert (a.braced is None) == (b.braced is None)  # braced alike: the same struts added
        if a.braced is not None:
            assert np.array_equal(a.braced.lattice.edges, b.braced.lattice.edges)
            assert a.bracing["struts"] == b.bracing["struts"] and a.bracing["rigid"] == b.bracing["rigid"]
    assert batch[0].converged and batch[1].converged
    assert not batch[2].converged and batch[2].iterations == 4000 and batch[2].phase == "grow"


def test_batch_rejects_what_it_cannot_run():
    with pytest.raises(ParamError, match="at least one scene"):
        simulate_batch([], "cpu")
    cube = load_scene("cube").replace(simulation={"nodes": 10})
    with pytest.raises(ParamError, match="verlet_skin"):
        simulate_batch([cube, cube.replace(simulation={"verlet_skin": 0.5})], "cpu")


def test_limit_and_interrupt_end_like_single_runs():
    """Off the --every schedule: the closing sample holds the l0 and pad the controller left, as in simulate."""
    import signal

    cube = load_scene("cube")
    scenes = [cube.replace(simulation={"nodes": 12, "seed": 1, "max_iterations": 37}, output={"every": 10}),
              cube.replace(simulation={"nodes": 20, "seed": 2, "max_iterations": 53}, output={"every": 10})]
    for scene, b in zip(scenes, simulate_batch(scenes, "cpu", handle_signals=False), strict=True):
        a = simulate(scene, "cpu", handle_signals=False)
        assert a.log == b.log and a.final.l0 == b.final.l0 and a.iterations == b.iterations
    scene = cube.replace(simulation={"nodes": 12, "seed": 3}, output={"every": 10})

    def interrupt_at_41(it, *_):
        if it == 41:
            signal.raise_signal(signal.SIGINT)

    a = simulate(scene, "cpu", progress=interrupt_at_41, progress_every=1)
    (b,) = simulate_batch([scene], "cpu", progress=interrupt_at_41, progress_every=1)
    assert a.interrupted and b.interrupted and a.interrupted_by == b.interrupted_by == "SIGINT"
    assert a.iterations == b.iterations == 41 and a.log == b.log


def nan_after(monkeypatch, iteration: int, world: int) -> None:
    """A NaN in world ``world``'s first slot once ``iteration`` iterations are done (found at the next check)."""
    from run_helpers import after_iteration

    def fault(stepper):
        x = stepper.state.x.numpy()
        x[stepper.start[world]] = np.nan
        stepper.state.x.assign(x)

    after_iteration(monkeypatch, iteration, fault)


@pytest.mark.parametrize("resident", [True, False])
def test_a_world_that_goes_non_finite_stops_alone(monkeypatch, resident):
    from warp_lattice.engine.simulate_batch import batchable
    from warp_lattice.experiment.batch import simulate_worlds

    nan_after(monkeypatch, 150, world=1)
    cube = load_scene("cube")
    scenes = [cube.replace(simulation={"nodes": 12, "seed": 1, "max_iterations": 400}),
              cube.replace(simulation={"nodes": 15, "seed": 2, "max_iterations": 400})]
    a, b = simulate_batch(scenes, "cpu", check_every=100, handle_signals=False, resident=resident)
    assert b.fault and b.fault["kind"] == "non_finite" and b.fault["iteration"] == 200 and not b.converged
    assert b.fault["message"].startswith("world 1 (cube, 15 nodes, seed 2): run stopped at iteration 200")
    assert b.final is None and b.invariants["non_finite"] >= 1 and b.invariants["checks"] == 2  # no sample yet
    assert b.iterations == 200 and a.fault is None and a.iterations == 400
    monkeypatch.undo()
    assert a.log == simulate(scenes[0], "cpu", handle_signals=False).log
    assert batchable(scenes) and not batchable([scenes[0], scenes[1].replace(simulation={"verlet_skin": 0.5})])
    from warp_lattice.experiment.tasks import Task

    tasks = [Task("cube", 10, 1, {"simulation": {"verlet_skin": 0.0, "max_iterations": 300}})]
    (r,) = simulate_worlds(tasks, "cpu")  # a scene a batch cannot run falls back to simulate
    assert r.iterations == 300 and r.log == simulate(tasks[0].build_scene(), "cpu", handle_signals=False).log


def test_random_batches_equal_single_runs():
    """Property: any batch of short random runs (N, seed, compressions, limit, every) equals the single runs."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    run = st.tuples(st.integers(4, 40), st.integers(1, 99), st.integers(0, 1), st.integers(50, 900),
                    st.integers(20, 300))

    @settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.lists(run, min_size=1, max_size=4))
    def check(runs):
        cube = load_scene("cube")
        scenes = [cube.replace(simulation={"nodes": n, "seed": s, "max_iterations": m}, compression={"count": c},
                               output={"every": e}) for n, s, c, m, e in runs]
        for scene, b in zip(scenes, simulate_batch(scenes, "cpu", handle_signals=False), strict=True):
            a = simulate(scene, "cpu", handle_signals=False)
            assert (a.iterations, a.phase, a.counters) == (b.iterations, b.phase, b.counters)
            assert a.log == b.log

    check()


def test_a_batch_too_large_for_the_memory_is_refused(monkeypatch):
    from warp_lattice.errors import MemoryLimitError
    from warp_lattice.scene import memory

    cube = load_scene("cube")
    scenes = [cube.replace(simulation={"nodes": 2000, "seed": s}) for s in range(1, 6)]
    one = memory.estimate(scenes[0].params, 1.0).total(2000, cpu=True)[1]
    monkeypatch.setattr(memory, "host_available", lambda: 2.0 * one / memory.USABLE_FRACTION)  # two fit, five not
    with pytest.raises(MemoryLimitError, match="a batch of 5 runs"):
        simulate_batch(scenes, "cpu")
