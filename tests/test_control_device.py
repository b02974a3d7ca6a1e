"""The device controller (kernels/control.py) against the scalar Controller: every decision bit for bit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import warp as wp
from controller_streams import StatsStream, check_same, make_world, probes, same_state, warmed_worlds
from reference_controller import ReferenceController, stats
from warp_lattice.kernels import control as kc
from warp_lattice.kernels import rows as kw

from warp_lattice.engine import draws
from warp_lattice.engine.control import PHASES, RULES, DeviceControl
from warp_lattice.engine.controller import Controller, Phase
from warp_lattice.engine.draws import stream_key
from warp_lattice.scene.params import CompressionParams, ControllerParams
from warp_lattice.scene.scale import Scale

wp.set_module_options({"enable_backward": False})  # as the project's kernel modules


@wp.kernel
def _draws(key: wp.array(dtype=wp.uint64), counter: wp.array(dtype=wp.int64), out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = kc.draw(key[i], counter[i])


def test_draws_are_the_host_draws(device):
    keys = [stream_key(s) for s in (0, 1, 2, 12345, 2**40 + 7)]
    pairs = [(k, c) for k in keys for c in (0, 1, 2, 3, 1000, 2**31, 2**50)]
    out = wp.zeros(len(pairs), dtype=wp.float64, device=device)
    wp.launch(_draws, len(pairs), inputs=[wp.array(np.array([k for k, _ in pairs], dtype=np.uint64), dtype=wp.uint64,
                                                   device=device),
                                          wp.array(np.array([c for _, c in pairs], dtype=np.int64), dtype=wp.int64,
                                                   device=device), out], device=device)
    assert out.numpy().tolist() == [draws.uniform(k, c) for k, c in pairs]
    assert all(1 <= draws.kick_seed(u) <= 2**31 - 2 for u in (0.0, 0.5, 1.0 - 2.0**-53))


class Probe:
    """The fill probe's answers for each world in turn (the same sequence whoever asks), and the asks counted."""

    def __init__(self, worlds: int, seed: int):
        rng = np.random.default_rng(seed)
        self.answers = [iter(rng.random(100_000) < 0.6) for _ in range(worlds)]
        self.asked = [0] * worlds

    def __call__(self, w: int) -> bool:
        self.asked[w] += 1
        return bool(next(self.answers[w]))


def rows(arrays, device):
    """The stepper's rows of the statistics: int32 (B, WS), the counts and the speed's float32 bits."""
    min_valence, max_valence, speed, below, above, *moving = arrays
    b = len(speed)
    st = np.zeros((b, kw.WS_COLUMNS), dtype=np.int32)
    st[:, kw.WS_MIN], st[:, kw.WS_MAX], st[:, kw.WS_BELOW], st[:, kw.WS_ABOVE] = min_valence, max_valence, below, above
    if moving:
        st[:, kw.WS_MOVING] = moving[0]
    st[:, kw.WS_SPEED] = np.asarray(speed, dtype=np.float32).view(np.int32)
    return wp.array(st, dtype=wp.int32, device=device)


def each(probe):
    """A probe of one world as DeviceControl asks it: for a list of worlds at once."""
    return lambda worlds: [probe(w) for w in worlds]


def run_both(ref: list[Controller], mine: list[Controller], stream: StatsStream, iterations: int, device,
             probe_seed: int | None = 5):
    """Drive the scalar controllers ``ref`` and a DeviceControl of ``mine`` through the same statistics."""
    probes = None
    if probe_seed is not None:
        probes = (Probe(len(ref), probe_seed), Probe(len(ref), probe_seed))
        for w, c in enumerate(ref):
            c.fill_probe = (lambda w=w: probes[0](w))
    control = DeviceControl(mine, device, fill_probe=each(probes[1]) if probes else None)
    kicks = 0
    for it in range(iterations):
        arrays = f32(stream.next())
        ds = [c.update(s) for c, s in zip(ref, stream.scalar(arrays), strict=True)]
        bd = control.update(rows(arrays, device))
        check_same(ds, bd, it)
        kicks += int((bd.kick_sigma > 0).sum())
    control.sync_to()
    for a, b in zip(ref, mine, strict=True):
        a.fill_probe = None
        assert same_state(a, b)
    if probes:
        assert probes[0].asked == probes[1].asked
    return control, kicks, probes


def test_worlds_equal_their_controllers(device):
    b = 36
    ref, mine = [make_world(i) for i in range(b)], [make_world(i) for i in range(b)]
    control, kicks, probes = run_both(ref, mine, StatsStream(ref, seed=3), 2500, device)
    phases = {c.phase for c in ref}
    assert kicks > 0 and sum(probes[0].asked) > 0 and sum(c.counters.breaker for c in ref) > 0
    assert sum(c.counters.refill for c in ref) > 0 and sum(c.counters.fill_checks for c in ref) > 0
    assert len(phases) >= 3 and sum(c.compressions for c in ref) > 0
    assert sum(c.counters.expand_capped for c in ref) > 0 and sum(c.refill_settled for c in ref) >= 0


def test_part_way_and_done_worlds_go_on_alike(device):
    """Built from controllers already advanced (as from a checkpoint), some done: the same continuation."""
    b = 12
    ref, mine = [make_world(i) for i in range(b)], [make_world(i) for i in range(b)]
    warm = StatsStream(ref, seed=8)
    for it in range(600):
        rows = warm.scalar(warm.next())
        for w in range(b):
            if it < 50 * w:
                ref[w].update(rows[w])
                mine[w].update(rows[w])
    for c in (ref[1], mine[1]):  # one world done
        band = (c.params.valence_min, c.params.valence_max)
        for _ in range(100_000):
            if c.done:
                break
            c.update(stats(4, 10, c.scale.v_eps * (2.0 if c.phase in (Phase.PAD_DOWN, Phase.PAD_UP) else 0.5),
                           band=band))
    assert ref[1].done and same_state(ref[1], mine[1])
    run_both(ref, mine, StatsStream(ref, seed=9), 800, device, probe_seed=None)


def test_exact_thresholds(device):
    """Speed exactly v_eps (float32-exact), counts at the allowance, the pad landing on its bottom, l0 on the cap."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=20_000)

    def world(i):
        p = ControllerParams(relax_l0_cap=1.0625, expand_during_pad=i % 2 == 1, jam_window=10 + i)
        return ReferenceController(p, CompressionParams(count=1 + i // 2), scale, pad_top=64.0, pad_bottom=32.0,
                          key=stream_key(i))

    ref, mine = [world(i) for i in range(4)], [world(i) for i in range(4)]
    control = DeviceControl(mine, device)
    allow = ref[0].outlier_allowance
    at_eps = stats(3, 12, 0.25, allow, allow, (3, 12))
    below_eps = stats(3, 12, float(np.nextafter(np.float32(0.25), np.float32(0.0))), 0, 0, (3, 12))
    schedule = ([below_eps] + [at_eps] * 16 + [below_eps] + [at_eps] * 16 + [at_eps] * 60 + [below_eps]) * 2
    for it, s in enumerate(schedule):
        ds = [c.update(s) for c in ref]
        arrays = tuple(np.full(4, v) for v in (s.min_valence, s.max_valence, s.max_speed, s.below, s.above))
        check_same(ds, control.update(rows(arrays, device)), it)
    assert all(c.done for c in ref) and control.done.all()
    control.sync_to()
    assert all(same_state(a, b) for a, b in zip(ref, mine, strict=True))


def test_one_world(device):
    for i in itertools.islice(range(40), 3, 40, 11):
        ref, mine = [make_world(i)], [make_world(i)]
        run_both(ref, mine, StatsStream(ref, seed=i, switch=0.01), 1200, device)


def test_needs_a_controller():
    with pytest.raises(ValueError, match="at least one"):
        DeviceControl([], "cpu")
    c = make_world(0)
    with pytest.raises(ValueError, match="more than once"):
        DeviceControl([c, c], "cpu")


def test_event_bits_are_the_kernels():
    from warp_lattice.engine.control import EVENTS

    assert [bit for bit, _ in EVENTS] == [int(kc.E_BEFORE), int(kc.E_AFTER), int(kc.E_COMPRESSION), int(kc.E_KICK)]


def f32(arrays):
    """The stream's arrays with the speed rounded as the stepper's float32 rows hold it."""
    return arrays[:2] + (arrays[2].astype(np.float32).astype(np.float64),) + arrays[3:]


def test_the_still_test_counts_the_moving_nodes(device):
    """With ``still_fraction``, a lattice whose largest move is far above v_eps but with no more nodes than the
    allowance moving that fast is still (equilibrium); one node more, and it moves (expansion); without it, the
    largest move decides. The device decides as the reference."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=20_000)

    def world(fraction):
        return ReferenceController(ControllerParams(still_fraction=fraction), CompressionParams(count=1), scale,
                                   pad_top=64.0, pad_bottom=32.0, key=stream_key(3))

    for fraction, moving, rule in ((0.001, 20, "equilibrium"), (0.001, 21, "expand"), (0.0, 0, "expand"),
                                   (0.0, 20_000, "expand")):
        ref, mine = world(fraction), world(fraction)
        assert ref.still_allowance == (20 if fraction else -1)
        control = DeviceControl([mine], device)
        s = stats(3, 12, 40.0, 0, 0, (3, 12), moving)
        d = ref.update(s)
        arrays = tuple(np.full(1, v) for v in (s.min_valence, s.max_valence, s.max_speed, s.below, s.above, moving))
        bd = control.update(rows(arrays, device))
        check_same([d], bd, 0)
        assert d.rule == rule and (("before_compression" in d.events) == (rule == "equilibrium"))
    quiet = stats(3, 12, 0.1, 0, 0, (3, 12), 20_000)  # below v_eps: still without the allowance, moving with it
    assert world(0.0).update(quiet).rule == "equilibrium" and world(0.001).update(quiet).rule == "expand"


@pytest.mark.parametrize("phase, compressions, between, moving, still", [
    (Phase.PAD_HOLD, 0, 0.01, 200, True),     # a hold: the between allowance (200 of 20,000)
    (Phase.PAD_HOLD, 0, 0.01, 201, False),
    (Phase.PAD_HOLD, 0, -1.0, 150, False),    # -1: still_fraction's allowance (20) there too
    (Phase.RELAX, 1, 0.01, 150, True),        # a relax before the last compression's
    (Phase.RELAX, 2, 0.01, 150, False),       # the last relax ends "after compression": still_fraction's test
    (Phase.GROW, 0, 0.01, 150, False),        # the growth ends "before compression": the same
    (Phase.PAD_HOLD, 0, 0.0, 0, False),       # 0: the largest move (40 > v_eps) decides in the hold
])
def test_the_between_still_test_holds_the_holds_and_the_relaxes_before_the_last(device, phase, compressions,
                                                                                 between, moving, still):
    """``still_fraction_between``: the holds and the relaxes before the last compression's end at their own still
    allowance; the growth and the last relax, whose lattices are measured, at ``still_fraction``'s. The device
    decides as the reference."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=20_000)
    params = ControllerParams(still_fraction=0.001, still_fraction_between=between, refill=False)

    def world():
        c = ReferenceController(params, CompressionParams(count=2), scale, pad_top=64.0, pad_bottom=32.0,
                                key=stream_key(3))
        c.phase, c.compressions, c.l0_before = phase, compressions, c.l0
        c.pad = c.pad_bottom if phase is Phase.PAD_HOLD else c.pad_top
        return c

    ref, mine = world(), world()
    assert ref.still_allowance == 20
    assert ref.still_allowance_between == {0.01: 200, -1.0: 20, 0.0: -1}[between]
    assert ref.rest_speed == scale.v_eps
    control = DeviceControl([mine], device)
    s = stats(3, 12, 40.0, 0, 0, (3, 12), moving)
    d = ref.update(s)
    arrays = tuple(np.full(1, v) for v in (s.min_valence, s.max_valence, s.max_speed, s.below, s.above, moving))
    check_same([d], control.update(rows(arrays, device)), 0)
    assert (d.rule == "equilibrium") == still, d.rule


def test_random_streams_cover_every_rule_phase_and_event(device):
    b, iterations = 40, 5000
    ref, mine = warmed_worlds(b, seed=5)
    ask_ref, asked_ref = probes(ref)
    for w, c in enumerate(ref):
        c.fill_probe = (lambda w=w: ask_ref(w))
    ask_dev, asked_dev = probes(mine)
    control = DeviceControl(mine, device, fill_probe=each(ask_dev))
    stream = StatsStream(ref, seed=6)
    rules, phases = np.zeros(len(RULES), int), np.zeros(len(PHASES), int)
    events, kicks, silent_jams, levels, zero_l0, let_be, settled = set(), 0, 0, set(), 0, 0, 0
    for it in range(iterations):
        arrays = f32(stream.next())
        ds = [c.update(s) for c, s in zip(ref, stream.scalar(arrays), strict=True)]
        bd = control.update(rows(arrays, device))
        check_same(ds, bd, it)
        if it % 100 == 0 or bd.events:
            assert [bd.decision(w) for w in range(b)] == ds
        rules += np.bincount(bd.rule, minlength=len(RULES))
        phases += np.bincount(control.phase, minlength=len(PHASES))
        events.update(e for _, e in bd.events)
        kicks += int(np.count_nonzero(bd.kick_sigma))
        silent_jams += int(np.count_nonzero((bd.kick_seed > 0) & (bd.kick_sigma == 0)))
        levels.update(c._kick_level for c in ref)
        let_be = max(let_be, max(c.let_be for c in ref))
        settled += sum(c.refill_settled for c in ref)
        zero_l0 += int(np.count_nonzero((bd.l0 == 0) & (bd.rule == RULES.index("lower"))))
    assert (rules > 0).all(), dict(zip(RULES, rules.tolist(), strict=True))
    assert (phases > 0).all(), dict(zip(PHASES, phases.tolist(), strict=True))
    assert events == {"before_compression", "compression_done", "after_compression", "jam_kick"}
    assert kicks > 20 and silent_jams > 0 and max(levels) >= 3 and zero_l0 > 0
    assert sum(c.counters.expand_capped for c in ref) > 0
    assert 0 < control.done.sum() < b and (control.compressions == [c.compressions for c in ref]).all()
    assert asked_dev == asked_ref and sum(asked_ref) > 10  # the fill probe asked of the same worlds, as often
    assert sum(c.counters.refill for c in ref) > 0 and sum(c.counters.fill_checks for c in ref) > 0
    assert settled > 0  # a refill stalled and stopped, on both sides
    assert sum(c.counters.lower_futile for c in ref) > 0 and let_be > 0  # failure mode 6, on both sides
    assert sum(c.counters.jam_let_be for c in ref) > 0  # failure mode 7, on both sides
    grown = [c for c in ref if c.grow_refill_from > 0]  # failure mode 8, on both sides, some to the growth's cap
    assert sum(c.counters.grow_fill_checks for c in ref) > 0 and grown
    assert any(c.refill_target >= c.params.grow_refill_cap * c.grow_refill_from for c in grown if c.l0_before > 0)
    assert sum(c.counters.refill_past_band for c in ref) > 0  # failure mode 9, on both sides
    assert sum(c.counters.relax_held for c in ref) > 0  # failure mode 11
    alone = [c for c in ref if c.params.refill_settled_check and not c.params.refill_past_band
             and c.params.relax_l0_over == 0]  # failure mode 12 where neither 9 nor 11 would check
    assert alone and sum(c.counters.refill_past_band for c in alone) > 0
    control.sync_to()
    for c in ref:
        c.fill_probe = None
    assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))


def test_sync_to_then_scalar_updates_continue_identically(device):
    b, split, iterations = 40, 1200, 2400
    ref, mine = warmed_worlds(b, seed=11)
    control = DeviceControl(mine, device)
    stream = StatsStream(ref, seed=12)
    for it in range(iterations):
        arrays = f32(stream.next())
        if it == split:
            control.sync_to()
            assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))
            assert all(type(c.l0) is float and type(c.iteration) is int and isinstance(c.phase, Phase) for c in mine)
        ds = [c.update(s) for c, s in zip(ref, stream.scalar(arrays), strict=True)]
        if it < split:
            check_same(ds, control.update(rows(arrays, device)), it)
        else:
            assert [c.update(s) for c, s in zip(mine, stream.scalar(arrays), strict=True)] == ds, f"iteration {it}"
    assert all(same_state(a, c) for a, c in zip(ref, mine, strict=True))
    assert sum(c.counters.jam_kicks for c in ref) > 0 and sum(c.compressions for c in ref) > 0


def test_a_jam_the_kicks_do_not_free_lets_its_nodes_be(device):
    """Failure mode 7: one node below the band and one above it for ever (the breaker every iteration). The kicks
    grow to their largest; at ``jam_let_be_level`` the two nodes are let be, no kick, and the phase comes to rest;
    the device decides every step alike, and 0 keeps the kicks for ever."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=100)

    def world(level):
        p = ControllerParams(jam_window=10, jam_min_flips=5, jam_let_be_level=level)
        return ReferenceController(p, CompressionParams(count=0), scale, pad_top=64.0, pad_bottom=32.0,
                                   key=stream_key(3))

    jammed, still = stats(2, 13, 1.0, 1, 1, (3, 12)), stats(2, 13, 0.1, 1, 1, (3, 12))
    for level in (8, 0):
        ref, mine = [world(level)], [world(level)]
        control = DeviceControl(mine, device)
        rules, kicks = [], 0
        for it in range(200):
            s = jammed if it < 150 else still
            ds = [ref[0].update(s)]
            arrays = tuple(np.full(1, v) for v in (s.min_valence, s.max_valence, s.max_speed, s.below, s.above))
            bd = control.update(rows(arrays, device))
            check_same(ds, bd, it)
            rules.append(ds[0].rule)
            kicks += ds[0].kick_sigma > 0
            if it == 100:
                let_be = (ref[0].let_be, ref[0].let_be_below)
            if ref[0].done:
                break
        control.sync_to()
        assert same_state(ref[0], mine[0])
        if level:  # 8 kicks (the level 0..7), the ninth jammed window lets the two be: the breaker stops
            assert kicks == 8 and ref[0].counters.jam_let_be == 1 and let_be == (1, 1)
            assert rules[89] == "breaker" and set(rules[90:150]) == {"expand"} and rules[150] == "equilibrium"
            assert ref[0].done and (ref[0].let_be, ref[0].let_be_below) == (0, 0)  # the next phase's own
        else:
            assert kicks == 20 and ref[0].counters.jam_let_be == 0 and not ref[0].done  # every window
            assert set(rules) == {"breaker"}


@pytest.mark.parametrize("holds", [True, False])
def test_a_let_be_in_a_relax_ends_its_refill_with_let_be_holds_l0(device, holds):
    """``let_be_holds_l0``: rule 7's let-be in a relax lowers the refill's target to the l0 it has and settles the
    refill (off: the refill aims on at the l0 before compression). The device decides as the reference."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=0.125, v_eps=0.25, pad_step=2.0, l0_start=100.0,
                  nodes=100)

    def world():
        p = ControllerParams(jam_window=10, jam_min_flips=5, jam_let_be_level=2, let_be_holds_l0=holds)
        c = ReferenceController(p, CompressionParams(count=1), scale, pad_top=64.0, pad_bottom=32.0,
                                key=stream_key(3))
        c.phase, c.compressions, c.l0_before, c.refill_target = Phase.RELAX, 1, 150.0, 150.0
        return c

    ref, mine = world(), world()
    control = DeviceControl([mine], device)
    jammed = stats(2, 13, 1.0, 1, 1, (3, 12))
    for it in range(30):
        d = ref.update(jammed)
        arrays = tuple(np.full(1, v) for v in (jammed.min_valence, jammed.max_valence, jammed.max_speed,
                                               jammed.below, jammed.above))
        check_same([d], control.update(rows(arrays, device)), it)
    control.sync_to()
    assert same_state(ref, mine)
    assert ref.counters.jam_let_be == 1 and ref.let_be == 1  # two kicks (windows 10, 20), the third lets them be
    if holds:
        assert ref.refill_settled and ref.refill_target == ref.l0 < 150.0
    else:
        assert not ref.refill_settled and ref.refill_target == 150.0
