"""The largest |v| and drift of an iteration, reduced through per-slot partial maxima, equal NumPy's maxima."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import integrate, reduce

from warp_lattice.state import MOTION_SLOTS, STAT_QUEUED, STAT_SPEED_BITS, LatticeState, stats_seed


@pytest.mark.parametrize("n", [1, 7, MOTION_SLOTS, 3 * MOTION_SLOTS + 5, 20000])
def test_speed_and_drift_maxima_equal_numpy(device, n):
    rng = np.random.default_rng(n)
    x = rng.uniform(-50, 50, (n, 3))
    v = rng.normal(0, 2, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 4  # a few fast nodes among slow ones
    t_build = x + rng.normal(0, 0.3, (n, 3))
    s = LatticeState(x, device, 8)
    s.v.assign(v.astype(np.float32))
    s.t_build.assign(t_build.astype(np.float32))
    for scale in (1.0, 0.25):  # the fold clears the slots: a second, slower iteration has its own smaller maxima
        v_now = (v * scale).astype(np.float32)
        expected_speed = np.linalg.norm(v_now, axis=1).max()
        expected_drift = np.linalg.norm(x.astype(np.float32) + v_now - t_build.astype(np.float32), axis=1).max()
        s.v.assign(v_now)
        s.x.assign(x.astype(np.float32))
        wp.launch(integrate.predict_positions_with_drift, n, inputs=[s.x, s.v, s.t_build, s.t, s.motion_partial],
                  device=device)
        wp.launch(integrate.move_and_damp, n, inputs=[s.x, s.v, 0.9, s.motion_partial], device=device)
        threads = min(n, 65536)
        s.stats.assign(stats_seed())
        wp.launch(reduce.valence_stats, threads, inputs=[s.valence, n, threads, 3, 12, s.stats, s.motion_partial],
                  device=device)
        speed, drift = s.stats.numpy()[STAT_SPEED_BITS:STAT_QUEUED].view(np.float32)
        assert speed == pytest.approx(expected_speed, rel=1e-6)
        assert drift == pytest.approx(expected_drift, rel=1e-6)
        assert not s.motion_partial.numpy().any()


def test_per_world_maxima_through_partial_slots(device):
    """Worlds of 5, 300 and 20,000 nodes, maxima spread over 1, 4, 256 or 1,024 slots a world: each world's own."""
    from warp_lattice.kernels import worlds as wk

    sizes = [5, 300, 20000]
    rng = np.random.default_rng(4)
    n = sum(sizes)
    world = np.repeat(np.arange(3, dtype=np.int32), sizes)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = (rng.normal(0, 2, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 4).astype(np.float32)
    t_build = (x + rng.normal(0, 1, (n, 3))).astype(np.float32)
    for slots in (1, 4, 256, 1024):
        arr = {k: wp.array(a, dtype=wp.vec3, device=device) for k, a in (("x", x), ("v", v), ("tb", t_build))}
        t = wp.zeros(n, dtype=wp.vec3, device=device)
        w_arr = wp.array(world, dtype=wp.int32, device=device)
        active = wp.ones(3, dtype=wp.int32, device=device)
        wf = wp.array(np.tile(np.array([0, 0, 0, 0, 0, 0.9], np.float32), (3, 1)), dtype=wp.float32, device=device)
        partial = wp.zeros((3 * slots, 2), dtype=wp.int32, device=device)
        motion = wp.zeros((3, 2), dtype=wp.float32, device=device)
        wp.launch(wk.predict_worlds, n, inputs=[arr["x"], arr["v"], w_arr, active, arr["tb"], t, slots, partial],
                  device=device)
        wp.launch(wk.move_and_damp_worlds, n, inputs=[arr["x"], arr["v"], w_arr, active, wf, slots, partial],
                  device=device)
        wp.launch(wk.fold_motion_worlds, 3 * slots, inputs=[slots, partial, motion], device=device)
        got = motion.numpy()
        bounds = np.cumsum([0, *sizes])
        for w in range(3):
            sl = slice(bounds[w], bounds[w + 1])
            assert got[w, 0] == pytest.approx(np.linalg.norm(v[sl], axis=1).max(), rel=1e-6)
            assert got[w, 1] == pytest.approx(np.linalg.norm(x[sl] + v[sl] - t_build[sl], axis=1).max(), rel=1e-6)
        assert not partial.numpy().any()


def test_a_nan_speed_reads_as_infinite(device):
    """NaN bits do not order as floats: a NaN speed or drift is taken as +inf, never as rest, on both paths."""
    from warp_lattice.kernels import worlds as wk

    n = 3000
    rng = np.random.default_rng(9)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = rng.normal(0, 1, (n, 3)).astype(np.float32)
    v[1234] = [np.nan, 0.0, 0.0]
    s = LatticeState(x, device, 8)
    s.v.assign(v)
    s.t_build.assign(x)
    wp.launch(integrate.predict_positions_with_drift, n, inputs=[s.x, s.v, s.t_build, s.t, s.motion_partial],
              device=device)
    wp.launch(integrate.move_and_damp, n, inputs=[s.x, s.v, 0.9, s.motion_partial], device=device)
    s.stats.assign(stats_seed())
    wp.launch(reduce.valence_stats, n, inputs=[s.valence, n, n, 3, 12, s.stats, s.motion_partial], device=device)
    assert np.all(np.isposinf(s.stats.numpy()[STAT_SPEED_BITS:STAT_QUEUED].view(np.float32)))

    world = np.zeros(n, dtype=np.int32)
    partial = wp.zeros((4, 2), dtype=wp.int32, device=device)
    motion = wp.zeros((1, 2), dtype=wp.float32, device=device)
    xa, va, tb = (wp.array(a, dtype=wp.vec3, device=device) for a in (x, v, x))
    wa, active = wp.array(world, dtype=wp.int32, device=device), wp.ones(1, dtype=wp.int32, device=device)
    wf = wp.array(np.array([[0, 0, 0, 0, 0, 0.9]], np.float32), dtype=wp.float32, device=device)
    wp.launch(wk.predict_worlds, n, inputs=[xa, va, wa, active, tb, wp.zeros(n, dtype=wp.vec3, device=device), 4,
                                            partial], device=device)
    wp.launch(wk.move_and_damp_worlds, n, inputs=[xa, va, wa, active, wf, 4, partial], device=device)
    wp.launch(wk.fold_motion_worlds, 4, inputs=[4, partial, motion], device=device)
    assert np.all(np.isposinf(motion.numpy()))
