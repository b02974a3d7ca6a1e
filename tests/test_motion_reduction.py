"""The largest |v| and drift of an iteration, reduced through per-slot partial maxima, equal NumPy's maxima; the
count of nodes moving at the rest speed or faster equals NumPy's count."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import integrate, reduce, rows

from warp_lattice.engine.state import MOTION_SLOTS


def _maxima(device, x, v, t_build, sizes, slots, rest=None, counts=None):
    """(B, 2) speed and drift maxima of the worlds of ``sizes`` through ``slots`` partial rows a world (predict, the
    move, the fold), and the partial rows after the fold; ``rest`` (B,) the rest speeds (default 0: no count), whose
    counts of moving nodes are appended to ``counts`` where given."""
    b, n = len(sizes), len(x)
    arr = {k: wp.array(a, dtype=wp.vec3, device=device) for k, a in (("x", x), ("v", v), ("tb", t_build))}
    start = wp.array(np.cumsum([0, *sizes]).astype(np.int32), dtype=wp.int32, device=device)
    active = wp.ones(b, dtype=wp.int32, device=device)
    wf = wp.array(np.tile(np.array([0, 0, 0, 0, 0, 0.9, -1, 0, 1], np.float32), (b, 1)), dtype=wp.float32,
                  device=device)
    seed = np.zeros((b * slots, rows.WS_COLUMNS), np.int32)
    seed[:, rows.WS_MIN] = np.iinfo(np.int32).max
    partial = wp.array(seed, dtype=wp.int32, device=device)
    stats = wp.array(seed[:b], dtype=wp.int32, device=device)
    t = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(integrate.predict, n, inputs=[arr["x"], arr["v"], start, active, wf, arr["tb"], t, slots, partial],
              device=device)
    rest = wp.array(np.zeros(b, np.float32) if rest is None else np.asarray(rest, np.float32), dtype=wp.float32,
                    device=device)
    wp.launch(integrate.move_and_damp, n, inputs=[arr["x"], arr["v"], start, active, wf, rest, slots, partial],
              device=device)
    wp.launch(reduce.fold, b * slots, inputs=[slots, partial, stats], device=device)
    if counts is not None:
        counts.append(stats.numpy()[:, rows.WS_MOVING].copy())
    bits = stats.numpy()[:, rows.WS_SPEED:rows.WS_DRIFT + 1].copy()
    return bits.view(np.float32), partial.numpy(), seed


@pytest.mark.parametrize("n", [1, 7, MOTION_SLOTS, 3 * MOTION_SLOTS + 5, 20000])
def test_speed_and_drift_maxima_equal_numpy(device, n):
    rng = np.random.default_rng(n)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = (rng.normal(0, 2, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 4).astype(np.float32)  # a few fast among slow
    t_build = (x + rng.normal(0, 0.3, (n, 3))).astype(np.float32)
    slots = int(min(MOTION_SLOTS, max(1, n // 64)))
    for scale in (1.0, 0.25):  # the fold clears the slots: a second, slower iteration has its own smaller maxima
        v_now = (v * scale).astype(np.float32)
        got, partial, seed = _maxima(device, x, v_now, t_build, [n], slots)
        assert got[0, 0] == pytest.approx(np.linalg.norm(v_now, axis=1).max(), rel=1e-6)
        assert got[0, 1] == pytest.approx(np.linalg.norm(x + v_now - t_build, axis=1).max(), rel=1e-6)
        assert np.array_equal(partial, seed)  # reset for the next iteration


def test_per_world_maxima_through_partial_slots(device):
    """Worlds of 5, 300 and 20,000 nodes, maxima spread over 1, 4, 256 or 1,024 slots a world: each world's own."""
    sizes = [5, 300, 20000]
    rng = np.random.default_rng(4)
    n = sum(sizes)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = (rng.normal(0, 2, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 4).astype(np.float32)
    t_build = (x + rng.normal(0, 1, (n, 3))).astype(np.float32)
    for slots in (1, 4, 256, 1024):
        got, partial, seed = _maxima(device, x, v, t_build, sizes, slots)
        bounds = np.cumsum([0, *sizes])
        for w in range(3):
            sl = slice(bounds[w], bounds[w + 1])
            assert got[w, 0] == pytest.approx(np.linalg.norm(v[sl], axis=1).max(), rel=1e-6)
            assert got[w, 1] == pytest.approx(np.linalg.norm(x[sl] + v[sl] - t_build[sl], axis=1).max(), rel=1e-6)
        assert np.array_equal(partial, seed)  # reset for the next iteration


@pytest.mark.parametrize("slots", [1, 4, 256])
def test_moving_nodes_counted_per_world_equal_numpy(device, slots):
    """Worlds of 5, 300 and 20,000 nodes with rest speeds 0 (no count), 0.3 and 1.1: each world's count of nodes
    with |v| >= its rest speed is NumPy's; a NaN speed counts as moving; the rows are reset after the fold."""
    sizes, rest = [5, 300, 20000], [0.0, 0.3, 1.1]
    rng = np.random.default_rng(slots)
    n = sum(sizes)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = (rng.normal(0, 2, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 4).astype(np.float32)
    v[400] = [np.nan, 0.0, 0.0]
    counts = []
    _, partial, seed = _maxima(device, x, v, x, sizes, slots, rest, counts)
    speed = np.linalg.norm(v.astype(np.float32), axis=1)
    bounds = np.cumsum([0, *sizes])
    want = [0] + [int(((speed[bounds[w]:bounds[w + 1]] >= np.float32(rest[w])) |
                       np.isnan(speed[bounds[w]:bounds[w + 1]])).sum()) for w in (1, 2)]
    assert list(counts[0]) == want and 0 < want[2] < sizes[2]
    assert np.array_equal(partial, seed)


def test_a_nan_speed_reads_as_infinite(device):
    """NaN bits do not order as floats: a NaN speed or drift is taken as +inf, never as rest."""
    n = 3000
    rng = np.random.default_rng(9)
    x = rng.uniform(-50, 50, (n, 3)).astype(np.float32)
    v = rng.normal(0, 1, (n, 3)).astype(np.float32)
    v[1234] = [np.nan, 0.0, 0.0]
    for slots in (1, 4):
        got, _, _ = _maxima(device, x, v, x, [n], slots)
        assert np.all(np.isposinf(got))


@pytest.mark.parametrize("sizes,slots", [([1], 1), ([7, 300, 5], 1), ([20000], 256), ([3000, 70000, 11], 1024)])
def test_valence_counts_per_world_equal_numpy(device, sizes, slots):
    """The valence reduction over partial rows and its fold give each world's min, max, sum and band counts, from
    any launch size (a thread's nodes spanning worlds), and leave the rows reset."""
    rng = np.random.default_rng(len(sizes) + slots)
    n, b = sum(sizes), len(sizes)
    valence = rng.integers(0, 16, n).astype(np.int32)
    bands = np.array([[3, 12], [2, 9], [4, 14]][:b], np.int32)
    seed = np.zeros((b * slots, rows.WS_COLUMNS), np.int32)
    seed[:, rows.WS_MIN] = np.iinfo(np.int32).max
    bounds = np.cumsum([0, *sizes])
    for threads in (1, 3, min(n, 65536)):
        partial = wp.array(seed, dtype=wp.int32, device=device)
        stats = wp.array(seed[:b], dtype=wp.int32, device=device)
        wp.launch(reduce.valence_stats, threads,
                  inputs=[wp.array(valence, dtype=wp.int32, device=device),
                          wp.array(bounds.astype(np.int32), dtype=wp.int32, device=device),
                          wp.array(bands, dtype=wp.int32, device=device), n, threads, slots, partial], device=device)
        wp.launch(reduce.fold, b * slots, inputs=[slots, partial, stats], device=device)
        got = stats.numpy()
        for w in range(b):
            k = valence[bounds[w]:bounds[w + 1]]
            assert got[w, rows.WS_MIN] == k.min() and got[w, rows.WS_MAX] == k.max(), (threads, w)
            assert got[w, rows.WS_DEGREE_SUM] == k.sum()
            assert got[w, rows.WS_BELOW] == (k < bands[w, 0]).sum() and got[w, rows.WS_ABOVE] == (k > bands[w, 1]).sum()
        assert np.array_equal(partial.numpy(), seed)
