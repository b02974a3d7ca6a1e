"""BatchController: B worlds at once, each world bit-identical to its own scalar Controller."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from warp_lattice.controller import Controller, Phase, Stats
from warp_lattice.controller_batch import PHASES, RULES, BatchController
from warp_lattice.params import CompressionParams, ControllerParams, Params
from warp_lattice.scale import Scale, run_scale

NODES = (60, 900, 4_000, 30_000, 250_000)


def make_world(i: int) -> Controller:
    """World i: its own N, envelope, band rules, jam detector, compressions, pad travel and Generator."""
    r = np.random.default_rng(1000 + i)
    nodes = NODES[i % len(NODES)]
    controller = {
        "valence_min": [3, 2, 4, 3][i % 4],
        "valence_max": [12, 12, 11, 13][(i // 2) % 4],
        "outlier_fraction": [0.0, 1e-4, 1e-3][i % 3],
        "l0_start": [0.0, 2e-4, 0.03][(i // 3) % 3],
        "relax_l0_cap": [0.0, 1.002, 1.15][(i // 2) % 3],
        "expand_during_pad": bool(i % 2),
        "lock_expansion_after_lowering": bool((i // 4) % 2),
        "jam_window": [10, 50, 73][i % 3],
        "jam_min_flips": [2, 3, 5][(i // 5) % 3],
        "jam_max_net_steps": [0.0, 4.0, 20.0][(i // 7) % 3],
        "jam_during_pad_travel": i % 5 == 2,
        "kick_fraction": 0.0 if i % 11 == 4 else 0.02,
        "kick_growth": [1.0, 1.7, 2.0][i % 3],
        "kick_max_fraction": 0.25,
        "breaker_min_steps": [2.0, 1.5][i % 2],
        "breaker_max_steps": [10.0, 7.25][i % 2],
    }
    compression = {"count": i % 4, "depth": float(r.uniform(0.3, 0.7)), "pad_step_ratio": [1.0, 0.5, 3.0][i % 3]}
    params = Params().replace(simulation={"nodes": nodes}, controller=controller, compression=compression)
    scale = run_scale(params, float(r.uniform(200.0, 3000.0)) ** 3)
    top = 0.5 * scale.L + float(r.uniform(-1.0, 1.0))
    bottom = top - scale.pad_step * float(r.uniform(6.0, 45.0))
    return Controller(params.controller, params.compression, scale, pad_top=top, pad_bottom=bottom,
                      rng=np.random.default_rng(77 + 13 * i))


class StatsStream:
    """Random per-world statistics in stretches of one mode: settled, moving, noisy band, alternating, both ends
    broken, and exact thresholds (speed at v_eps or just below it, counts at the allowance)."""

    WEIGHTS = (0.02, 0.53, 0.15, 0.13, 0.07, 0.10)

    def __init__(self, worlds, seed: int, switch: float = 0.015):
        self.rng = np.random.default_rng(seed)
        self.v_eps = np.array([c.scale.v_eps for c in worlds])
        self.allow = np.array([c.outlier_allowance for c in worlds])
        self.band = [(c.params.valence_min, c.params.valence_max) for c in worlds]
        self.vmin, self.vmax = (np.array(v) for v in zip(*self.band, strict=True))
        self.switch = switch
        self.mode = self.rng.choice(6, size=len(worlds), p=self.WEIGHTS)

    def next(self):
        r, b, mode = self.rng, len(self.v_eps), self.mode
        flip = r.random(b) < self.switch
        mode[flip] = r.choice(6, size=int(flip.sum()), p=self.WEIGHTS)
        noisy = r.random((2, b)) < 0.2
        one = r.random(b) < 0.5
        both = r.random(b) < 0.8
        low = np.select([mode == 2, mode == 3, mode == 4], [noisy[0], one, both | one], False)
        high = np.select([mode == 2, mode == 3, mode == 4], [noisy[1], ~one, both | ~one], False)
        fast = self.v_eps * r.uniform(1.0, 5.0, b)
        slow = self.v_eps * r.uniform(0.0, 0.999, b)
        edge = np.where(r.random(b) < 0.002, np.nextafter(self.v_eps, 0.0), self.v_eps)
        # settling (in the band and below v_eps) is rare outside the settled mode: the phases last
        rare = r.random(b) < 0.001
        speed = np.select([mode == 0, mode == 5, mode == 2],
                          [np.where(one, slow, fast), edge, np.where(low | high | rare, slow, fast)], fast)
        inside = np.where(mode == 5, self.allow, r.integers(0, self.allow + 1, (2, b)))
        outside = self.allow + r.integers(1, 4, (2, b))
        below, above = np.where(low, outside[0], inside[0]), np.where(high, outside[1], inside[1])
        min_valence, max_valence = self.vmin - low, self.vmax + high
        return min_valence, max_valence, speed, below, above

    def scalar(self, arrays, counted: bool = True) -> list[Stats]:
        """Each world's Stats for these arrays."""
        rows = zip(*(a.tolist() for a in arrays), self.band, strict=True)
        if not counted:
            return [Stats(mn, mx, speed) for mn, mx, speed, *_ in rows]
        return [Stats(*row) for row in rows]


def bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.int64)


def check_same(ds, bd, it):
    """The scalar decisions ds (one per world) against the batch decision bd, floats bit for bit."""
    where = f"iteration {it}"
    np.testing.assert_array_equal(bits([d.l0 for d in ds]), bits(bd.l0), err_msg=f"l0, {where}")
    np.testing.assert_array_equal(bits([d.pad_height for d in ds]), bits(bd.pad_height), err_msg=f"pad, {where}")
    assert [d.rule for d in ds] == [RULES[c] for c in bd.rule], where
    np.testing.assert_array_equal(bits([d.kick_sigma for d in ds]), bits(bd.kick_sigma), err_msg=f"sigma, {where}")
    assert [d.kick_seed for d in ds] == bd.kick_seed.tolist(), where
    assert [(w, e) for w, d in enumerate(ds) for e in d.events] == bd.events, where


def same_state(a: Controller, b: Controller) -> bool:
    """Every field but the Generator equal (floats bit for bit), and the Generators in the same state."""
    def plain(c):
        return {f.name: (v.hex() if isinstance(v := getattr(c, f.name), float) else v)
                for f in dataclasses.fields(c) if f.name != "rng"}
    return plain(a) == plain(b) and a.rng.bit_generator.state == b.rng.bit_generator.state


def warmed_worlds(b: int, seed: int):
    """Two identical sets of b worlds, each world advanced by its own number (0-400) of scalar updates."""
    ref, mine = [make_world(i) for i in range(b)], [make_world(i) for i in range(b)]
    stream = StatsStream(ref, seed)
    warm = np.random.default_rng(seed + 1).integers(0, 400, b)
    for it in range(int(warm.max())):
        stats = stream.scalar(stream.next())
        for w in np.flatnonzero(warm > it):
            assert ref[w].update(stats[w]) == mine[w].update(stats[w])
    assert len(set(c.iteration for c in ref)) > b // 2
    return ref, mine


def probes(worlds):
    """Per world a fill probe that answers "fills" at every third question (the same sequence for both sides)."""
    asked = [0] * len(worlds)

    def ask(w):
        asked[w] += 1
        return asked[w] % 3 == 0

    return ask, asked


def test_batch_equals_scalar_controllers_on_random_streams():
    b, iterations = 40, 6000
    ref, mine = warmed_worlds(b, seed=5)
    ask_ref, asked_ref = probes(ref)
    for w, c in enumerate(ref):
        c.fill_probe = (lambda w=w: ask_ref(w))
    batch = BatchController(mine)
    batch.fill_probe, asked_batch = probes(mine)
    stream = StatsStream(ref, seed=6)
    rules, phases = np.zeros(len(RULES), int), np.zeros(len(PHASES), int)
    events, kicks, silent_jams, levels, zero_l0 = set(), 0, 0, set(), 0
    for it in range(iterations):
        arrays = stream.next()
        ds = [c.update(s) for c, s in zip(ref, stream.scalar(arrays), strict=True)]
        bd = batch.update(*arrays)
        check_same(ds, bd, it)
        if it % 100 == 0 or bd.events:
            assert [bd.decision(w) for w in range(b)] == ds
        rules += np.bincount(bd.rule, minlength=len(RULES))
        phases += np.bincount(batch.phase, minlength=len(PHASES))
        events.update(e for _, e in bd.events)
        kicks += int(np.count_nonzero(bd.kick_sigma))
        silent_jams += int(np.count_nonzero((bd.kick_seed > 0) & (bd.kick_sigma == 0)))
        levels.update(c._kick_level for c in ref)
        zero_l0 += int(np.count_nonzero((bd.l0 == 0) & (bd.rule == RULES.index("lower"))))
    # the run went through everything it is meant to check
    assert (rules > 0).all(), dict(zip(RULES, rules.tolist(), strict=True))
    assert (phases > 0).all(), dict(zip(PHASES, phases.tolist(), strict=True))
    assert events == {"before_compression", "compression_done", "after_compression", "jam_kick"}
    assert kicks > 20 and silent_jams > 0 and max(levels) >= 3 and zero_l0 > 0
    assert sum(c.counters.expand_capped for c in ref) > 0
    assert 0 < batch.done.sum() < b and (batch.compressions == [c.compressions for c in ref]).all()
    assert asked_batch == asked_ref and sum(asked_ref) > 10  # the fill probe asked of the same worlds, as often
    assert sum(c.counters.refill for c in ref) > 0 and sum(c.counters.fill_checks for c in ref) > 0
    assert any(c.refill_settled for c in ref)  # a refill stalled and stopped (the scalar and batch alike)
    batch.sync_to()
    for c in mine:
        c.fill_probe = None
    for c in ref:
        c.fill_probe = None
    assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))


def test_sync_to_then_scalar_updates_continue_identically():
    b, split, iterations = 40, 1200, 2400
    ref, mine = warmed_worlds(b, seed=11)
    batch = BatchController(mine)
    stream = StatsStream(ref, seed=12)
    for it in range(iterations):
        arrays = stream.next()
        if it == split:
            batch.sync_to()
            assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))
            assert all(type(c.l0) is float and type(c.iteration) is int and isinstance(c.phase, Phase) for c in mine)
        ds = [c.update(s) for c, s in zip(ref, stream.scalar(arrays), strict=True)]
        if it < split:
            check_same(ds, batch.update(*arrays), it)
        else:
            assert [c.update(s) for c, s in zip(mine, stream.scalar(arrays), strict=True)] == ds, f"iteration {it}"
    assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))
    assert sum(c.counters.jam_kicks for c in ref) > 0 and sum(c.compressions for c in ref) > 0


def settled(c: Controller, limit: int = 10_000) -> Controller:
    """Drive c to done: equilibrium where a phase waits for one, motion while the pad travels."""
    for _ in range(limit):
        if c.done:
            return c
        c.update(Stats(4, 10, c.scale.v_eps * (2.0 if c.phase in (Phase.PAD_DOWN, Phase.PAD_UP) else 0.5)))
    raise AssertionError("never done")


def test_done_worlds_stay_unchanged():
    worlds = [settled(make_world(i)) if i % 2 else make_world(i) for i in range(6)]
    before = [(c.l0, c.pad, c.iteration, c.rng.bit_generator.state) for c in worlds]
    batch = BatchController(worlds)
    assert batch.done.tolist() == [False, True] * 3
    n = len(worlds)
    both = (np.full(n, 2), np.full(n, 13), np.full(n, 1e9), np.full(n, 10**6), np.full(n, 10**6))
    for _ in range(60):  # the breaker fires in the others, with jam kicks
        d = batch.update(*both)
        assert [RULES[r] for r in d.rule[1::2]] == ["done"] * 3
        assert all(w % 2 == 0 for w, _ in d.events) and not d.kick_sigma[1::2].any() and not d.kick_seed[1::2].any()
        assert all(d.decision(w) == Controller.update(worlds[w], Stats(2, 13, 1e9)) for w in range(1, n, 2))
    assert (batch.iteration[1::2] == [before[w][2] for w in range(1, n, 2)]).all()
    batch.sync_to()
    for w in range(1, n, 2):
        c = worlds[w]
        assert (c.l0, c.pad, c.iteration, c.rng.bit_generator.state) == before[w]
    assert all(worlds[w].rng.bit_generator.state != before[w][3] for w in range(0, n, 2))


@pytest.mark.parametrize("counted", [True, False])
def test_one_world_equals_its_controller(counted):
    """B = 1; without counts (below/above None) the rules use min/max valence, as a Stats without counts."""
    for i in (3, 9, 14):
        ref, batch = make_world(i), BatchController([make_world(i)])
        stream = StatsStream([ref], seed=i, switch=0.01)
        for it in range(1000):
            arrays = stream.next()
            d = ref.update(stream.scalar(arrays, counted)[0])
            bd = batch.update(*arrays) if counted else batch.update(*arrays[:3])
            check_same([d], bd, it)
            assert bd.decision(0) == d
        batch.sync_to()
        assert same_state(ref, batch.controllers[0])


def test_exact_thresholds():
    """Speed exactly v_eps, counts exactly at the allowance, the pad landing exactly on its bottom and l0 exactly
    on the relax cap (binary-exact steps): each comparison on the same side as the scalar one."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=20_000)

    def world(i):
        p = ControllerParams(relax_l0_cap=1.0625, expand_during_pad=i % 2 == 1, jam_window=10 + i)
        return Controller(p, CompressionParams(count=1 + i // 2), scale, pad_top=64.0, pad_bottom=32.0,
                          rng=np.random.default_rng(i))

    ref = [world(i) for i in range(4)]
    batch = BatchController([world(i) for i in range(4)])
    allow = ref[0].outlier_allowance
    assert allow == 2
    at_eps, below_eps = Stats(3, 12, 0.25, allow, allow, (3, 12)), Stats(3, 12, np.nextafter(0.25, 0.0), 0, 0, (3, 12))
    schedule = ([below_eps] + [at_eps] * 16 + [below_eps] + [at_eps] * 16 + [at_eps] * 60 + [below_eps]) * 2
    landed, capped = set(), 0
    for it, s in enumerate(schedule):
        ds = [c.update(s) for c in ref]
        bd = batch.update(*(np.full(4, v) for v in (s.min_valence, s.max_valence, s.max_speed, s.below, s.above)))
        check_same(ds, bd, it)
        landed.update(it for c in ref if c.pad == 32.0 and c.phase is Phase.PAD_HOLD)
        capped += sum(c.l0 == 106.25 and c.counters.expand_capped > 0 for c in ref)
    assert 16 in landed and 15 not in landed and capped > 0 and all(c.done for c in ref)


def test_controllers_must_not_share_a_generator():
    a, b = make_world(0), make_world(1)
    b.rng = a.rng
    with pytest.raises(ValueError, match="own Generator"):
        BatchController([a, b])
    with pytest.raises(ValueError, match="more than once"):
        BatchController([a, a])


def test_update_time_for_410_worlds():
    worlds = [make_world(i) for i in range(410)]
    batch = BatchController(worlds)
    stream = StatsStream(worlds, seed=3)
    feeds = [stream.next() for _ in range(200)]
    quiet = (np.full(410, 3), np.full(410, 12), np.array([2.0 * c.scale.v_eps for c in worlds]),
             np.zeros(410, int), np.zeros(410, int))
    for _ in range(100):
        batch.update(*quiet)
    t0 = time.perf_counter()
    for _ in range(1000):
        batch.update(*quiet)
    t1 = time.perf_counter()
    for f in feeds:
        batch.update(*f)
    t2 = time.perf_counter()
    print(f"\nBatchController.update, B=410: {(t1 - t0) * 1e3:.1f} us without draws, "
          f"{(t2 - t1) / len(feeds) * 1e6:.1f} us on random streams")
    assert batch.iteration.max() == 1300
