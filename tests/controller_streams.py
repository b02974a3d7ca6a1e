"""Random controller worlds and statistics streams: what the device controller is checked against the scalar one on."""

from __future__ import annotations

import dataclasses

import numpy as np
from reference_controller import ReferenceController

from warp_lattice.engine.control import RULES
from warp_lattice.engine.controller import Controller
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.iteration import IterationStats
from warp_lattice.scene.params import Params
from warp_lattice.scene.scale import run_scale

NODES = (60, 900, 4_000, 30_000, 250_000)


def make_world(i: int) -> Controller:
    """World i: its own N, envelope, band rules, jam detector, compressions, pad travel and draws' key."""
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
        "lower_follow_ratio": [0.0, 1.001][(i // 7) % 2],
        "jam_let_be_level": 8 if i % 4 == 1 else (2 if i % 7 == 5 else 0),
        "still_fraction": [0.0, 0.0, 0.05, 0.2, 1e-4][i % 5],
        "still_fraction_between": [-1.0, 0.3, 0.0, -1.0, 0.1, 0.45][(i // 2) % 6],
        "let_be_holds_l0": i % 3 != 0,
        "grow_refill_cap": [2.0, 0.0, 1.003][(i // 3) % 3],
        "refill_past_band": i % 6 != 1,
        "relax_l0_over": 0.01 if i % 7 == 3 else (1e-4 if i % 7 == 6 else 0.0),
        "refill_settled_check": i % 5 in (1, 4),
        "refill_settled_check_last": i % 10 == 4 or i == 19,  # (19: count 3, rules 9 and 11 off: it decides)
    }
    compression = {"count": i % 4, "depth": float(r.uniform(0.3, 0.7)), "pad_step_ratio": [1.0, 0.5, 3.0][i % 3]}
    params = Params().replace(simulation={"nodes": nodes}, controller=controller, compression=compression)
    scale = run_scale(params, float(r.uniform(200.0, 3000.0)) ** 3)
    top = 0.5 * scale.L + float(r.uniform(-1.0, 1.0))
    bottom = top - scale.pad_step * float(r.uniform(6.0, 45.0))
    return ReferenceController(params.controller, params.compression, scale, pad_top=top, pad_bottom=bottom,
                      key=stream_key(77 + 13 * i))


class StatsStream:
    """Random per-world statistics in stretches of one mode: settled, moving, noisy band, alternating, both ends
    broken, and exact thresholds (speed at v_eps or just below it, counts at the allowance)."""

    WEIGHTS = (0.02, 0.53, 0.15, 0.13, 0.07, 0.10)

    def __init__(self, worlds, seed: int, switch: float = 0.015):
        self.rng = np.random.default_rng(seed)
        self.between_rng = np.random.default_rng(seed + 1_000_003)
        self.v_eps = np.array([c.scale.v_eps for c in worlds])
        self.allow = np.array([c.outlier_allowance for c in worlds])
        self.still = np.array([c.still_allowance for c in worlds])
        """The still test's allowance (-1: the largest speed's test, the moving count ignored)."""
        self.still_between = np.array([c.still_allowance_between for c in worlds])
        """...and that of the holds and the relaxes before the last."""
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
        # the moving count agrees with the speed (a fast lattice has more than the still allowance moving), but at
        # the allowance itself in the exact-threshold mode; where the still test is off it is noise, never read
        still = np.maximum(self.still, 0)
        moving = np.where(speed >= self.v_eps, still + r.integers(1, 4, b), r.integers(0, still + 1, b))
        moving = np.where(mode == 5, still + (r.random(b) < 0.5), moving)
        moving = np.where(self.still < 0, r.integers(0, 50, b), moving)
        # now and then at the between allowance (the phase decides which one the rules read), from a stream of its
        # own: the rest of the stream stays as it was
        q = self.between_rng
        near = (self.still_between >= 0) & (self.still_between != self.still) & (q.random(b) < 0.3)
        between = self.still_between + q.integers(0, 2, b) - (q.random(b) < 0.3)
        moving = np.where(near, np.maximum(between, 0), moving)
        return min_valence, max_valence, speed, below, above, moving

    def scalar(self, arrays) -> list[IterationStats]:
        """Each world's IterationStats for these arrays."""
        rows = zip(*(a.tolist() for a in arrays), self.band, strict=True)
        return [IterationStats(0, mn, mx, speed, below, above, band, moving)
                for mn, mx, speed, below, above, moving, band in rows]


def bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.int64)


def check_same(ds, bd, it):
    """The scalar decisions ds (one per world) against the device decision bd, floats bit for bit."""
    where = f"iteration {it}"
    np.testing.assert_array_equal(bits([d.l0 for d in ds]), bits(bd.l0), err_msg=f"l0, {where}")
    np.testing.assert_array_equal(bits([d.pad_height for d in ds]), bits(bd.pad_height), err_msg=f"pad, {where}")
    assert [d.rule for d in ds] == [RULES[c] for c in bd.rule], where
    np.testing.assert_array_equal(bits([d.kick_sigma for d in ds]), bits(bd.kick_sigma), err_msg=f"sigma, {where}")
    assert [d.kick_seed for d in ds] == bd.kick_seed.tolist(), where
    assert [(w, e) for w, d in enumerate(ds) for e in d.events] == bd.events, where


def same_state(a: Controller, b: Controller) -> bool:
    """Every field equal (floats bit for bit), the draws' counters among them."""
    def plain(c):
        return {f.name: (v.hex() if isinstance(v := getattr(c, f.name), float) else v)
                for f in dataclasses.fields(c)}
    return plain(a) == plain(b)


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


