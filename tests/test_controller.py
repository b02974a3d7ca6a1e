"""The l0 controller and the compression process (SPEC.md, controller and compression), without Warp."""

import re

import numpy as np
import pytest
from reference_controller import ReferenceController, stats

from warp_lattice import load_scene, simulate
from warp_lattice.engine.controller import Phase
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.iteration import IterationStats
from warp_lattice.scene.params import CompressionParams, ControllerParams, Params
from warp_lattice.scene.scale import Scale, run_scale

STEP = 0.1
EQUILIBRIUM = stats(4, 10, 0.0)
MOVING = stats(4, 10, 1.0)
LOW = stats(2, 10, 1.0)
HIGH = stats(4, 13, 1.0)
BOTH = stats(2, 13, 1.0)


def make(pad_step=50.0, l0_start=100.0, controller=None, compression=None, seed=0):
    """Pad from 500 to 0 in 10 steps of 50; l0 starts at 100 in steps of 0.1; v_eps 0.01."""
    scale = Scale(L=1000.0, spacing=100.0, factor=1.0, l0_step=STEP, v_eps=0.01, pad_step=pad_step,
                  l0_start=l0_start)
    return ReferenceController(ControllerParams(**(controller or {})), CompressionParams(**(compression or {})), scale,
                      pad_top=500.0, pad_bottom=0.0, key=stream_key(seed))


def to_phase(c, phase, limit=100):
    """Drive c (equilibrium where a phase waits for one, motion while the pad travels) into ``phase``."""
    for _ in range(limit):
        if c.phase is phase:
            return
        c.update(MOVING if c.phase in (Phase.PAD_DOWN, Phase.PAD_UP) else EQUILIBRIUM)
    raise AssertionError(f"never reached {phase}, stuck in {c.phase}")


def test_thesis_numbers_in_the_1000_cube():
    s = run_scale(Params().replace(simulation={"nodes": 100}), 1000.0**3)
    assert (s.L, s.factor) == pytest.approx((1000.0, 1.0))
    assert (s.l0_step, s.v_eps, s.pad_step, s.l0_start) == pytest.approx((0.1, 0.01, 0.1, 0.0))
    big = run_scale(Params().replace(simulation={"nodes": 8000}), 1000.0**3)
    assert big.factor == pytest.approx(0.5) and big.l0_step == pytest.approx(0.05)
    assert big.spacing == pytest.approx(50.0) and big.v_eps == pytest.approx(0.005)
    twice = run_scale(Params().replace(simulation={"nodes": 100}, compression={"pad_step_ratio": 3.0}), 8e9)
    assert twice.l0_step == pytest.approx(0.2) and twice.pad_step == pytest.approx(0.6)


@pytest.mark.parametrize("nodes", [8, 100, 1000, 8000, 10**7])
def test_the_spacing_pace_ties_every_step_to_the_spacing(nodes):
    p = Params().replace(simulation={"nodes": nodes}, controller={"pace": "spacing"},
                         compression={"pad_step_ratio": 7.0})  # the thesis pace's ratio plays no part
    s = run_scale(p, 2000.0**3)
    assert s.spacing == pytest.approx(2000.0 / nodes ** (1 / 3))
    assert (s.l0_step, s.v_eps, s.pad_step) == pytest.approx((1e-3 * s.spacing, 1e-4 * s.spacing, 1e-2 * s.spacing))
    thesis = run_scale(p.replace(controller={"pace": "thesis"}), 2000.0**3)
    assert (thesis.L, thesis.spacing, thesis.l0_start) == (s.L, s.spacing, s.l0_start)
    if nodes == 1000:  # at the reference size the two paces share l0_step and v_eps; only the pads differ
        assert (thesis.l0_step, thesis.v_eps) == pytest.approx((s.l0_step, s.v_eps))
        assert (thesis.pad_step, s.pad_step) == pytest.approx((7 * thesis.l0_step, 10 * s.l0_step))


@pytest.mark.parametrize("nodes", [1000, 10**6, 8 * 10**6, 10**7, 10**8])
def test_the_pad_stroke_bound_caps_the_pads_iterations(nodes):
    """spacing_pad_stroke = K: the pad crosses L / 2 in at most K iterations; below (2 spacing_pad_step K)^3 nodes
    (10^6 at K = 5,000) it keeps spacing_pad_step, and the bound moves nothing else."""
    p = Params().replace(simulation={"nodes": nodes}, controller={"pace": "spacing"})
    free = run_scale(p, 2000.0**3)
    bound = run_scale(p.replace(controller={"spacing_pad_stroke": 5000}), 2000.0**3)
    assert (bound.l0_step, bound.v_eps, bound.spacing) == (free.l0_step, free.v_eps, free.spacing)
    assert free.pad_step == pytest.approx(1e-2 * free.spacing)
    strokes = (2000.0 / 2) / np.array([free.pad_step, bound.pad_step])
    assert strokes[1] <= 5000 * (1 + 1e-12)
    if nodes <= 10**6:
        assert bound.pad_step == free.pad_step
    else:
        assert strokes[1] == pytest.approx(5000) and strokes[0] == pytest.approx(nodes ** (1 / 3) / 2 / 1e-2)
    thesis = run_scale(p.replace(controller={"pace": "thesis", "spacing_pad_stroke": 5000}), 2000.0**3)
    assert thesis == run_scale(p.replace(controller={"pace": "thesis"}), 2000.0**3)  # the thesis pace: no part


@pytest.mark.parametrize("field,value,words", [("pace", "fast", "must be one of thesis, spacing"),
                                               ("spacing_pad_stroke", -1, "must be 0 (no bound) or a positive"),
                                               ("spacing_pad_stroke", 2.5, "must be int, got float 2.5"),
                                               ("spacing_pad_step", 0.0, "must lie in (0, 1]"),
                                               ("spacing_v_eps", 2.0, "must lie in (0, 1]"),
                                               ("still_fraction", 0.7, "must lie in [0, 0.5)"),
                                               ("still_fraction", -0.1, "must lie in [0, 0.5)"),
                                               ("still_fraction_between", -0.5, "must be -1 (as still_fraction)"),
                                               ("still_fraction_between", 0.5, "or lie in [0, 0.5)"),
                                               ("grow_refill_cap", 0.5, "must be 0 (off) or > 1"),
                                               ("grow_refill_cap", 1.0, "must be 0 (off) or > 1")])
def test_a_bad_pace_is_one_line(field, value, words):
    from warp_lattice.errors import ParamError

    with pytest.raises(ParamError, match=re.escape(words)):
        Params().replace(controller={field: value})


def test_lower_raise_expand_equilibrium():
    c = make()
    d = c.update(HIGH)
    assert (d.rule, d.l0) == ("lower", pytest.approx(100.0 - STEP))
    c = make()
    d = c.update(LOW)
    assert (d.rule, d.l0) == ("raise", pytest.approx(100.0 + STEP))
    d = c.update(MOVING)
    assert (d.rule, d.l0) == ("expand", pytest.approx(100.0 + 2 * STEP))
    d = c.update(stats(3, 12, 0.0099))  # band ends included; below v_eps
    assert d.rule == "equilibrium" and d.l0 == pytest.approx(100.0 + 2 * STEP)
    assert d.events == ("before_compression",) and c.phase is Phase.PAD_DOWN and c.l0_before == d.l0
    counters = c.counters.as_dict()
    assert (counters["raise"], counters["expand"], counters["equilibrium"], counters["lower"]) == (1, 1, 1, 0)


def test_expansion_uses_v_eps_as_threshold():
    c = make()
    assert c.update(stats(4, 10, 0.01)).rule == "expand"  # |v| >= v_eps moves


def test_breaker_when_both_ends_of_the_band_are_broken():
    c = make()
    sizes = []
    for _ in range(200):
        before = c.l0
        d = c.update(BOTH)
        assert d.rule == "breaker"
        sizes.append(d.l0 - before)
    sizes = np.array(sizes) / STEP
    assert (np.abs(sizes) >= 2 - 1e-9).all() and (np.abs(sizes) <= 10 + 1e-9).all()
    assert (sizes > 0).sum() > 60 and (sizes < 0).sum() > 60
    assert np.abs(sizes).std() > 1.5  # random size, not a fixed step
    assert c.counters.breaker == 200 and c.counters.lower == c.counters.raise_ == 0


def test_breaker_is_reproducible_from_the_seed():
    runs = [make(seed=s).update(BOTH).l0 for s in (5, 5, 6)]
    assert runs[0] == runs[1] != runs[2]


def test_l0_never_negative():
    c = make(l0_start=0.05, controller={"lower_follow_ratio": 0.0})
    assert c.update(HIGH).l0 == 0.0
    assert c.update(HIGH).l0 == 0.0
    c = make(l0_start=0.05)  # with failure mode 6's rule a lowering to nothing is futile: the node is let be
    assert c.update(HIGH).l0 == 0.0 and c.let_be == 1 and c.update(HIGH).rule == "expand"


@pytest.mark.parametrize("phase", [Phase.PAD_DOWN, Phase.PAD_HOLD, Phase.PAD_UP])
def test_no_expansion_during_pad_phases_by_default(phase):
    c = make()
    to_phase(c, phase)
    l0 = c.l0
    d = c.update(MOVING)
    assert d.rule == "wait" and d.l0 == l0 and not c.expansion_allowed()
    # the valence-band rules still act
    assert c.update(LOW).rule == "raise"


@pytest.mark.parametrize("phase", [Phase.PAD_DOWN, Phase.PAD_HOLD, Phase.PAD_UP])
def test_expansion_during_pad_phases_when_asked(phase):
    c = make(controller={"expand_during_pad": True})
    to_phase(c, phase)
    l0 = c.l0
    d = c.update(MOVING)
    assert d.rule == "expand" and d.l0 == pytest.approx(l0 + STEP)


def test_lowering_locks_expansion_for_the_rest_of_the_phase():
    c = make(controller={"expand_during_pad": True})
    assert c.update(MOVING).rule == "expand"
    assert c.update(HIGH).rule == "lower"
    for _ in range(5):
        assert c.update(MOVING).rule == "wait"
    assert c.update(LOW).rule == "raise"  # raising is not expansion: still allowed
    assert c.update(MOVING).rule == "wait"
    assert c.update(EQUILIBRIUM).events == ("before_compression",)  # a new phase: the lock is gone
    assert c.phase is Phase.PAD_DOWN and c.update(MOVING).rule == "expand"


def test_lock_resets_when_relax_begins():
    c = make(controller={"refill": False})  # (the refill, which comes first in relax, has tests of its own)
    to_phase(c, Phase.PAD_UP)
    c.update(HIGH)
    assert c.lowered
    while c.phase is Phase.PAD_UP:
        c.update(MOVING)
    assert c.phase is Phase.RELAX and not c.lowered
    assert c.update(MOVING).rule == "expand"


def test_lock_can_be_switched_off():
    c = make(controller={"lock_expansion_after_lowering": False})
    c.update(HIGH)
    assert c.update(MOVING).rule == "expand"


def test_relax_cap_at_a_multiple_of_the_before_compression_l0():
    c = make(controller={"relax_l0_cap": 1.05})
    to_phase(c, Phase.RELAX)
    assert c.l0_before == pytest.approx(100.0)
    rules = [c.update(MOVING).rule for _ in range(100)]
    assert c.l0 <= 105.0 + 1e-9 and c.l0 > 105.0 - STEP
    assert rules[:45] == ["expand"] * 45 and rules[-1] == "wait"
    assert c.counters.expand_capped == rules.count("wait") > 0
    # the cap only limits expansion: the band rules still raise past it
    assert c.update(LOW).l0 > 105.0


def test_relax_cap_off():
    c = make(controller={"relax_l0_cap": 0.0})
    to_phase(c, Phase.RELAX)
    start = c.l0
    for _ in range(200):
        c.update(MOVING)
    assert c.l0 == pytest.approx(start + 200 * STEP) and c.l0 > 1.15 * c.l0_before


def jam_controller(**extra):
    return make(controller={"jam_window": 10, "jam_min_flips": 3, "jam_max_net_steps": 2.0, "kick_fraction": 0.02,
                            "kick_growth": 2.0, "kick_max_fraction": 0.1, **extra})


def window(c, pattern):
    """Feed one window (10 updates) of LOW/HIGH; the decision at its end."""
    ds = [c.update(s) for s in pattern]
    assert all(d.kick_sigma == 0 for d in ds[:-1])
    return ds[-1]


def test_alternating_jam_triggers_growing_capped_kicks():
    c = jam_controller()
    sigmas = []
    for _ in range(5):
        d = window(c, [LOW, HIGH] * 5)
        assert "jam_kick" in d.events and d.kick_seed > 0
        sigmas.append(d.kick_sigma / c.l0)
    np.testing.assert_allclose(sigmas, [0.02, 0.04, 0.08, 0.1, 0.1])
    assert c.counters.jam_kicks == 5
    # a window with net progress (7 raises, 3 lowers: 4 steps > jam_max_net_steps) is no jam and steps the
    # growth back one level: the next jam gets the kick one level down (here still at the cap)
    d = window(c, [LOW] * 7 + [HIGH] * 3)
    assert d.kick_sigma == 0 and "jam_kick" not in d.events
    d = window(c, [HIGH, LOW] * 5)
    assert d.kick_sigma == pytest.approx(0.1 * c.l0)
    # five clean windows bring it back to the first kick
    for _ in range(5):
        assert window(c, [LOW] * 7 + [HIGH] * 3).kick_sigma == 0
    d = window(c, [HIGH, LOW] * 5)
    assert d.kick_sigma == pytest.approx(0.02 * c.l0)


def test_no_kick_without_enough_flips_or_breaker_firings():
    c = jam_controller()
    assert window(c, [LOW, HIGH] * 2 + [MOVING] * 6).kick_sigma == 0  # 2 flips each < jam_min_flips
    assert window(c, [BOTH] * 2 + [MOVING] * 8).kick_sigma == 0  # 2 breaker firings < jam_min_flips
    assert window(c, [MOVING] * 10).kick_sigma == 0
    assert c.counters.jam_kicks == 0


def test_a_persisting_simultaneous_jam_is_kicked():
    """The thesis's breaker only steps l0 at random; firing in most of a window, it is not freeing the jam."""
    c = jam_controller()
    d = window(c, [BOTH] * 10)
    assert "jam_kick" in d.events and d.kick_sigma == pytest.approx(0.02 * c.l0)
    assert c.counters.breaker == 10 and c.counters.jam_kicks == 1


def test_jam_needs_both_directions():
    c = jam_controller(jam_max_net_steps=20.0)
    assert window(c, [LOW] * 10).kick_sigma == 0
    assert window(c, [HIGH] * 10).kick_sigma == 0


def test_pad_travels_holds_and_returns():
    c = make(pad_step=30.0)
    assert c.update(EQUILIBRIUM).pad_height == 500.0 and c.phase is Phase.PAD_DOWN
    pads = []
    while c.phase is Phase.PAD_DOWN:
        pads.append(c.update(MOVING).pad_height)
    assert c.phase is Phase.PAD_HOLD
    want = [max(500.0 - 30.0 * i, 0.0) for i in range(1, len(pads) + 1)]
    np.testing.assert_allclose(pads, want)
    assert pads[-1] == 0.0 and len(pads) == 17
    for _ in range(20):  # holds at the bottom until equilibrium
        assert c.update(MOVING).pad_height == 0.0 and c.phase is Phase.PAD_HOLD
    assert c.update(EQUILIBRIUM).pad_height == 0.0 and c.phase is Phase.PAD_UP
    ups = []
    while c.phase is Phase.PAD_UP:
        d = c.update(MOVING)
        ups.append(d.pad_height)
    np.testing.assert_allclose(ups, [min(30.0 * i, 500.0) for i in range(1, len(ups) + 1)])
    assert d.events == ("compression_done",) and c.compressions == 1 and c.phase is Phase.RELAX
    for _ in range(5):
        assert c.update(MOVING).pad_height == 500.0


@pytest.mark.parametrize("count", [0, 1, 3])
def test_exactly_count_compressions_then_done(count):
    c = make(compression={"count": count})
    events = []
    for _ in range(10_000):
        if c.done:
            break
        # equilibrium every third iteration: the phases that wait for one get it, the pad keeps moving
        d = c.update(EQUILIBRIUM if c.iteration % 3 == 2 else MOVING)
        events.extend(d.events)
    assert c.done and c.compressions == count
    assert events == ["before_compression"] + ["compression_done"] * count + ["after_compression"]
    frozen = (c.l0, c.pad, c.iteration)
    d = c.update(BOTH)
    assert d.rule == "done" and (c.l0, c.pad, c.iteration) == frozen


def test_pad_only_moves_in_pad_phases():
    c = make()
    for s in (MOVING, LOW, HIGH, BOTH):
        assert c.update(s).pad_height == 500.0
    to_phase(c, Phase.RELAX)
    assert c.update(HIGH).pad_height == 500.0


def test_simulate_puts_the_pad_at_top_and_at_bottom_plus_depth_times_height():
    seen = {}

    def progress(it, ctrl, stats):
        seen.update(top=ctrl.pad_top, bottom=ctrl.pad_bottom, pad=ctrl.pad, step=ctrl.scale.pad_step)

    scene = load_scene("torus").replace(simulation={"nodes": 10, "max_iterations": 1},
                                        compression={"depth": 0.3, "pad_step_ratio": 2.0})
    simulate(scene, "cpu", progress=progress, progress_every=1)
    lo, hi = scene.envelope.bounds[:, 2]
    assert seen["top"] == pytest.approx(hi) and seen["pad"] == pytest.approx(hi)
    assert seen["bottom"] == pytest.approx(lo + 0.3 * (hi - lo))
    assert seen["step"] == pytest.approx(2.0 * 1e-4 * scene.envelope.scale)


def test_band_rules_allow_a_fraction_of_outliers_in_large_lattices():
    scale = run_scale(Params().replace(simulation={"nodes": 100_000}), 1e9)
    c = ReferenceController(Params().controller, Params().compression, scale, pad_top=500.0, pad_bottom=0.0,
                   key=stream_key(0))
    assert c.outlier_allowance == 10  # 1e-4 of 100,000
    band = (3, 12)
    assert c.update(stats(2, 13, 1.0, below=10, above=10, band=band)).rule == "expand"
    assert c.update(stats(2, 13, 1.0, below=11, above=0, band=band)).rule == "raise"
    assert c.update(stats(2, 13, 1.0, below=0, above=11, band=band)).rule == "lower"


def test_small_lattices_keep_the_thesis_rule_exactly():
    c = make()
    assert c.outlier_allowance == 0
    assert c.update(stats(2, 10, 1.0, below=1, above=0, band=(3, 12))).rule == "raise"


def test_no_jam_is_judged_while_the_pad_travels():
    jam = {"jam_window": 10, "jam_min_flips": 3, "jam_max_net_steps": 2.0}
    for during, kicked in ((False, False), (True, True)):
        c = make(pad_step=0.01, controller={**jam, "jam_during_pad_travel": during})
        to_phase(c, Phase.PAD_DOWN)
        sigmas = [c.update(BOTH).kick_sigma for _ in range(20)]
        assert c.phase is Phase.PAD_DOWN
        assert (max(sigmas) > 0) is kicked and (c.counters.jam_kicks > 0) is kicked


def press_down_lowering(c, lowerings=50):
    """Drive c to the bottom of the pad with ``lowerings`` lowerings of l0 on the way, then into relax."""
    to_phase(c, Phase.PAD_DOWN)
    for _ in range(lowerings):
        c.update(HIGH)
    to_phase(c, Phase.RELAX)


def test_refill_grows_l0_back_to_the_before_compression_l0_after_lowering_under_the_pad():
    """Failure mode 5: the pad made l0 drop; once the pad is back, l0 grows back to l0_before even while the
    lattice is still, and a lowering in relax does not lock the refill out."""
    c = make()
    press_down_lowering(c)
    assert c.l0 == pytest.approx(100.0 - 50 * STEP) and c.refill_target == pytest.approx(100.0)
    d = c.update(EQUILIBRIUM)  # still, but below l0_before: no equilibrium yet
    assert (d.rule, d.l0) == ("refill", pytest.approx(100.0 - 49 * STEP))
    assert c.update(HIGH).rule == "lower"  # the band rules come first...
    rules = [c.update(EQUILIBRIUM).rule for _ in range(60)]
    assert rules[:50] == ["refill"] * 50 and c.l0 == pytest.approx(100.0)  # ...and do not lock the refill
    assert rules[50] == "equilibrium" and c.phase is Phase.PAD_DOWN
    assert c.counters.refill == 51


def test_refill_off_is_the_rule_set_before_it():
    c = make(controller={"refill": False})
    press_down_lowering(c)
    low = c.l0
    c.update(EQUILIBRIUM)
    assert c.phase is Phase.PAD_DOWN and c.l0 == low


def test_a_still_lattice_that_does_not_fill_refills_further_up_to_the_cap():
    answers = []
    c = make(controller={"relax_l0_cap": 1.05, "refill_growth": 0.01})

    def probe():  # fills at the third look
        answers.append(c.l0)
        return len(answers) >= 3

    to_phase(c, Phase.RELAX)
    c.fill_probe = probe
    for _ in range(2000):
        if c.phase is not Phase.RELAX:
            break
        c.update(EQUILIBRIUM)
    assert answers == pytest.approx([100.0, 101.0, 102.01])  # asked at each still lattice, the target +1 % each
    assert c.counters.fill_checks == 2 and c.phase is Phase.PAD_DOWN
    capped = make(controller={"relax_l0_cap": 1.015, "refill_growth": 0.01})
    to_phase(capped, Phase.RELAX)
    capped.fill_probe = lambda: False  # never fills: the target stops at the cap, then relax ends
    for _ in range(2000):
        if capped.phase is not Phase.RELAX:
            break
        capped.update(EQUILIBRIUM)
    assert capped.phase is Phase.PAD_DOWN and capped.l0 == pytest.approx(101.5)


def test_a_growth_whose_still_lattice_does_not_fill_grows_on():
    """Failure mode 8: the growth's equilibrium asks the fill probe; while the lattice does not fill, the target
    rises by refill_growth from that l0, l0 grows to it one step an iteration (still or not, locked or not), and the
    growth ends where the probe says it fills: that l0 is the before-compression l0."""
    answers = []
    c = make(controller={"refill_growth": 0.01})

    def probe():  # fills at the third look
        answers.append(c.l0)
        return len(answers) >= 3

    c.fill_probe = probe
    c.update(HIGH)  # a lowering: rule 2 locks expansion for the rest of the growth
    rules = []
    for _ in range(2000):
        if c.phase is not Phase.GROW:
            break
        rules.append(c.update(EQUILIBRIUM).rule)
    start = 100.0 - STEP
    assert answers == pytest.approx([start, start * 1.01, start * 1.01**2])
    assert c.grow_refill_from == pytest.approx(start) and c.counters.grow_fill_checks == 2
    assert rules.count("refill") == c.counters.refill > 0 and c.counters.expand == 0
    assert c.phase is Phase.PAD_DOWN and c.l0_before == pytest.approx(start * 1.01**2)


def test_the_growths_refill_stops_at_its_cap_and_is_off_at_zero():
    capped = make(controller={"grow_refill_cap": 1.015, "refill_growth": 0.01})
    asked = []
    capped.fill_probe = lambda: asked.append(capped.l0) or False  # never fills
    to_phase(capped, Phase.PAD_DOWN, limit=2000)
    assert capped.l0_before == pytest.approx(101.5) and capped.counters.grow_fill_checks == 2 and len(asked) == 2
    for off in ({"grow_refill_cap": 0.0}, {"refill": False}):
        c = make(controller=off)
        c.fill_probe = lambda: pytest.fail("no probe in the growth")
        c.update(EQUILIBRIUM)
        assert c.phase is Phase.PAD_DOWN and c.l0_before == 100.0 and c.counters.grow_fill_checks == 0


def test_the_growths_refill_settles_where_the_band_holds_it():
    """A refill the band keeps lowering (no new highest l0 for refill_stall_windows jam windows) settles at its l0:
    the next equilibrium ends the growth there, unfilled, without asking again."""
    c = make(controller={"refill_stall_windows": 1, "jam_window": 100})
    c.fill_probe = lambda: False
    c.update(EQUILIBRIUM)
    assert c.phase is Phase.GROW and c.refill_target == pytest.approx(101.0)
    for _ in range(150):  # the band pushes back each refill step
        c.update(HIGH)
        c.update(EQUILIBRIUM)
        if c.refill_settled:
            break
    assert c.refill_settled and c.refill_target == c.l0 <= 100.0  # short of the 101 it aimed at
    c.fill_probe = lambda: pytest.fail("a settled refill asks no more")
    for _ in range(10):
        if c.phase is not Phase.GROW:
            break
        c.update(EQUILIBRIUM)
    assert c.phase is Phase.PAD_DOWN and c.l0_before == c.l0


def test_a_refill_that_makes_no_progress_stops_where_the_band_lets_it():
    """Refill and the band alternating (a node passes 12 each time l0 grows back): once l0 has not passed its highest
    value of the relax for refill_stall_windows jam windows, the refill target drops to l0 and the fill probe is no
    longer asked to raise it; a refill that progresses through a few lowerings is not stopped. (Without failure
    mode 9, which asks a settled refill's still lattice once more: the tests below.)"""
    c = make(controller={"jam_window": 10, "refill_stall_windows": 3, "jam_min_flips": 1000, "refill_past_band": False})
    asked = []
    press_down_lowering(c, lowerings=30)
    c.fill_probe = lambda: asked.append(c.l0) or False
    for _ in range(5):  # progress: two refills for each lowering
        c.update(EQUILIBRIUM), c.update(EQUILIBRIUM), c.update(HIGH)
    assert not c.refill_settled and c.relax_peak == pytest.approx(97.6) and c.l0 == pytest.approx(97.5)
    for _ in range(14):  # no progress: a refill back to the peak, a lowering, for 28 iterations
        c.update(EQUILIBRIUM), c.update(HIGH)
    assert not c.refill_settled
    c.update(EQUILIBRIUM)  # the 30th iteration without a new peak: the refill stops at this l0
    assert c.refill_settled and c.refill_target == pytest.approx(97.6)
    assert c.update(HIGH).rule == "lower" and c.refill_target == pytest.approx(97.6)
    assert [c.update(EQUILIBRIUM).rule for _ in range(2)] == ["refill", "equilibrium"]
    assert asked == [] and c.phase is Phase.PAD_DOWN
    to_phase(c, Phase.RELAX)
    assert not c.refill_settled and c.relax_peak == c.l0 and c.refill_target == pytest.approx(c.l0_before)


def settle_against_the_band(c, above_count=3):
    """A relax whose refill the band keeps pushing back (``above_count`` nodes passing 12 at each step) until it
    settles, then a still lattice."""
    press_down_lowering(c, lowerings=30)
    for _ in range(200):
        if c.refill_settled:
            break
        c.update(EQUILIBRIUM), c.update(stats(4, 13, 1.0, above=above_count))
    assert c.refill_settled and c.l0 < c.l0_before


@pytest.mark.parametrize("count", [3, 1])
def test_rule_12_in_the_last_relax_only_leaves_the_relaxes_between_to_rule_9(count):
    """``refill_settled_check_last``: a settled refill (rule 9 off) is asked the fill check in the relax after the
    last compression (count 1: the first relax is the last) and not in a relax between compressions (count 3),
    which goes on into the next compression."""
    c = make(controller={"jam_window": 10, "refill_stall_windows": 3, "jam_min_flips": 1000, "refill_past_band": False,
                         "refill_settled_check": True, "refill_settled_check_last": True},
             compression={"count": count})
    settle_against_the_band(c)
    assert c.compressions == 1
    answers = []
    c.fill_probe = lambda c=c, answers=answers: answers.append(c.l0) or len(answers) >= 2
    assert [c.update(EQUILIBRIUM).rule for _ in range(2)] == ["refill", "equilibrium"]
    if count > 1:
        assert answers == [] and c.phase is Phase.PAD_DOWN
    else:
        assert len(answers) == 1 and c.phase is Phase.RELAX and c.counters.refill_past_band == 1


def test_a_settled_refill_short_of_the_envelope_goes_on_past_the_band():
    """Failure mode 9: the band settled the refill below l0_before; the still lattice does not fill, so the refill's
    most nodes above the band are let be and it aims at l0_before again; then the same count above no longer
    lowers l0, and the relax ends where the lattice fills."""
    c = make(controller={"jam_window": 10, "refill_stall_windows": 3, "jam_min_flips": 1000})
    settle_against_the_band(c)
    answers = []
    c.fill_probe = lambda: answers.append(c.l0) or len(answers) >= 2
    rules = [c.update(EQUILIBRIUM).rule for _ in range(2)]  # back to the settled target, then still
    assert rules == ["refill", "equilibrium"] and c.phase is Phase.RELAX and not c.refill_settled
    assert c.let_be == 3 and c.refill_target == pytest.approx(100.0) and c.counters.refill_past_band == 1
    assert c.update(stats(4, 13, 1.0, above=3)).rule == "refill"  # the three are let be: no lowering...
    assert c.update(stats(4, 13, 1.0, above=4)).rule == "lower"  # ...a fourth is not
    for _ in range(300):
        if c.phase is not Phase.RELAX:
            break
        c.update(EQUILIBRIUM)
    assert c.phase is Phase.PAD_DOWN and c.l0 == pytest.approx(100.0) and answers[-1] == pytest.approx(100.0)
    assert len(answers) == 2 and c.counters.fill_checks == 0


def test_a_settled_refill_that_fills_or_without_the_rule_ends_where_it_is():
    for controller, probe in (({}, lambda: True), ({"refill_past_band": False}, lambda: pytest.fail("not asked"))):
        c = make(controller={"jam_window": 10, "refill_stall_windows": 3, "jam_min_flips": 1000, **controller})
        settle_against_the_band(c)
        c.fill_probe = probe
        assert [c.update(EQUILIBRIUM).rule for _ in range(2)] == ["refill", "equilibrium"]
        assert c.phase is Phase.PAD_DOWN and c.l0 == c.refill_target < c.l0_before
        assert c.counters.refill_past_band == 0


def above(count: int, speed: float = 1.0) -> IterationStats:
    """Moving, every node at valence >= 3, ``count`` nodes above 12 (counted)."""
    return stats(4, 13 if count else 12, speed, 0, count, (3, 12))


def test_a_lowering_the_lattice_follows_stops_and_lets_its_nodes_be():
    """Failure mode 6: in relax a node stays above the band while l0 falls (a free cluster shrinks with l0): once
    l0 is below 1 / lower_follow_ratio of where the lowering began, the node is let be and the refill goes on; a
    second node above, while l0 is still below that bound, is let be at once; a new phase forgets both."""
    c = make(controller={"lower_follow_ratio": 1.25})
    to_phase(c, Phase.RELAX)
    assert c.l0 == 100.0 and c.refill_target == 100.0
    rules = []
    while not c.counters.lower_futile:
        rules.append(c.update(above(1)).rule)
    assert set(rules) == {"lower"} and 199 <= len(rules) <= 201 and c.l0 < 80.0  # l0 < 100 / 1.25
    assert c.let_be == 1 and c.lower_from == 100.0 and not c.lowered
    # l0 is still below the bound: a second node above costs one step and is let be too
    assert [c.update(above(2)).rule for _ in range(3)] == ["lower", "refill", "refill"] and c.let_be == 2
    rules = [c.update(above(2)).rule for _ in range(300)]
    assert rules[0] == "refill" and set(rules) == {"refill", "expand"} and c.l0 > 100.0  # expansion unlocked
    # l0 back over the bound: a third node above is lowered for again
    assert [c.update(above(3)).rule for _ in range(3)] == ["lower"] * 3 and c.counters.lower_futile == 2
    to_phase(c, Phase.PAD_DOWN, limit=1000)
    assert c.let_be == 0 and c.lower_from == -1.0 and c.update(above(1)).rule == "lower"


def test_a_node_flickering_in_and_out_of_the_band_does_not_restart_the_run():
    """The lattice follows each lowering after a few iterations (the node drops under 12, then comes back as the
    lattice shrinks): the run still counts from where it began."""
    c = make(controller={"lower_follow_ratio": 1.25})
    to_phase(c, Phase.RELAX)
    rules = [c.update(above(int(k % 3 < 2))).rule for k in range(700)]  # two lowerings, one refill, ...
    assert rules[:3] == ["lower", "lower", "refill"] and c.counters.lower_futile == 1
    futile = c.counters.lower
    assert 398 <= futile <= 402 and rules[futile + futile // 2:] == ["refill"] * (700 - futile - futile // 2)


def test_a_lowering_is_judged_from_the_highest_l0_of_its_run():
    """A lowering early in relax (l0 95, the pad's doing) and the refill back to 100 in between: the run is judged
    from 100, the highest l0 it had at a lowering, so a node above is let be once l0 is below 80 (not 76)."""
    c = make(controller={"lower_follow_ratio": 1.25})
    press_down_lowering(c)
    assert c.phase is Phase.RELAX and c.l0 == pytest.approx(95.0)
    assert c.update(above(1)).rule == "lower" and c.lower_from == pytest.approx(95.0)
    while c.l0 < 100.0:
        assert c.update(above(0)).rule == "refill"
    while not c.counters.lower_futile:
        assert c.update(above(1)).rule == "lower"
    assert c.lower_from == pytest.approx(100.0) and 79.8 < c.l0 < 80.0


def test_a_lowering_that_brings_nodes_back_into_the_band_goes_on():
    """Each node that comes back into the band restarts the judged run: five nodes above, one coming in every 100
    lowerings, take l0 from 100 down to 50, past 100 / 1.25, without a futile lowering."""
    c = make(controller={"lower_follow_ratio": 1.25})
    to_phase(c, Phase.RELAX)
    for k in range(500):
        assert c.update(above(5 - k // 100)).rule == "lower"
    assert c.l0 == pytest.approx(50.0) and c.counters.lower_futile == 0
    assert c.lower_from == pytest.approx(60.0)


@pytest.mark.parametrize("pad_step, futile_after", [(1.0, None), (0.2, 238)])
def test_a_lowering_is_judged_against_the_pads_travel(pad_step, futile_after):
    """While the pad moves down, l0 may fall with the height left under it: a pad from 500 to 0 at depth 0.5 in steps
    of 1 halves the height in 500 iterations, and 400 lowerings of 0.1 (l0 100 -> 60, height 0.6) follow it; with
    steps of 0.2 the height is 0.92 after them, and l0 falls below 0.8 of it after about 238."""
    c = make(pad_step=pad_step, controller={"lower_follow_ratio": 1.25})
    to_phase(c, Phase.PAD_DOWN)
    rules = [c.update(above(1)).rule for _ in range(400)]
    if futile_after is None:
        assert rules == ["lower"] * 400 and c.counters.lower_futile == 0 and c.l0 == pytest.approx(60.0)
    else:
        assert c.counters.lower_futile == 1 and abs(rules.index("wait") - futile_after) <= 2


def test_lowering_is_not_judged_when_off():
    c = make(controller={"lower_follow_ratio": 0.0})
    to_phase(c, Phase.RELAX)
    assert [c.update(above(1)).rule for _ in range(400)] == ["lower"] * 400
    assert c.counters.lower_futile == 0 and c.let_be == 0 and c.l0 == pytest.approx(60.0)


def test_a_cluster_that_shrank_with_l0_now_refills_the_cube():
    """Cube, 46 nodes, seed 1, c_D = 1.25: after the first compression a node above 12 drove l0 from about 320 to
    about 5 and the lattice ended 22 units across in the 1000-cube (coverage 0). With failure mode 6's rule the run
    converges and fills; without it (lower_follow_ratio = 0) it does not. (Both without failure mode 8's growth
    refill, which now fills this growth before its compressions: the run then converges and fills with no futile
    lowering at all; and without failure mode 9, which would let the band's nodes be once the lowering settled.)"""
    scene = load_scene("cube").replace(simulation={"nodes": 46, "seed": 1, "c_D": 1.25, "max_iterations": 150_000})
    grown = simulate(scene, "cpu")
    assert grown.converged and not grown.unfilled and grown.counters["grow_fill_checks"] >= 1
    scene = scene.replace(controller={"grow_refill_cap": 0.0, "refill_past_band": False})
    fixed = simulate(scene, "cpu")
    assert fixed.converged and not fixed.unfilled and fixed.counters["lower_futile"] >= 1
    assert fixed.final.l0 > 200.0
    literal = simulate(scene.replace(controller={"lower_follow_ratio": 0.0}), "cpu")
    assert not literal.converged and literal.unfilled and literal.final.l0 < 50.0


@pytest.mark.parametrize("over", [0.0, 0.01])
def test_a_relax_holds_l0_at_its_refill_target(over):
    """Failure mode 11: nodes below the band in a relax raise l0 one step an iteration, past the refill's target
    (l0 before compression, 100) as far as they keep asking; with ``relax_l0_over`` the rises stop at (1 + over)
    times the target, a breaker's upward steps too, and once the lattice is still its nodes below the band are let
    be, so the relax ends at that l0 (and the next phase starts with none let be)."""
    c = make(controller={"relax_l0_over": over, "jam_min_flips": 1000})
    press_down_lowering(c, lowerings=30)
    assert c.phase is Phase.RELAX and c.refill_target == pytest.approx(100.0) and c.l0 < 100.0
    for _ in range(100):
        c.update(LOW)  # the lattice climbs back, its top nodes below the band
    if over == 0.0:
        assert c.l0 > 105.0 and c.counters.relax_held == 0
        return
    assert 100.9 < c.l0 <= 101.0 and c.counters.relax_held > 50
    for _ in range(40):
        c.update(BOTH)  # a breaker's random steps: down, and never up past the ceiling
        assert c.l0 <= 101.0
    still_low = stats(2, 10, 0.0)
    rules = []
    while c.phase is Phase.RELAX and len(rules) < 200:  # raised back to the ceiling, held, let be, at rest
        rules.append(c.update(still_low).rule)
    held = rules.index("wait")
    assert set(rules[:held]) <= {"raise"} and rules[held:] == ["wait", "equilibrium"] and 100.9 < c.l0 <= 101.0
    assert c.phase is Phase.PAD_DOWN and c.let_be_below == 0


@pytest.mark.parametrize("switch", [{}, {"relax_l0_over": 0.01}, {"refill_settled_check": True}])
def test_with_rule_11_or_12_a_settled_refill_is_still_checked_for_fill(switch):
    """Rule 11 lets a still lattice's nodes below the band be, so its relax must not end unchecked, and rule 12 asks
    for it alone: a refill the band settled (rule 9 off here) is asked whether its lattice fills; one that does not
    goes on, aiming at l0_before again. Without either no check is asked."""
    c = make(controller={"jam_window": 10, "refill_stall_windows": 3, "jam_min_flips": 1000,
                         "refill_past_band": False, **switch})
    settle_against_the_band(c)
    answers = []
    c.fill_probe = lambda c=c, answers=answers: answers.append(c.l0) or len(answers) >= 2
    assert [c.update(EQUILIBRIUM).rule for _ in range(2)] == ["refill", "equilibrium"]
    if not switch:
        assert answers == [] and c.phase is Phase.PAD_DOWN
        return
    assert len(answers) == 1 and c.phase is Phase.RELAX and not c.refill_settled
    assert c.refill_target == pytest.approx(100.0) and c.counters.refill_past_band == 1
    for _ in range(300):
        if c.phase is not Phase.RELAX:
            break
        c.update(EQUILIBRIUM)
    assert c.phase is Phase.PAD_DOWN and c.l0 == pytest.approx(100.0) and len(answers) == 2
