"""The controller's rules as kernels: one thread per world, its state in per-world rows of device arrays.

The rules, phases, refill, jam detector and kicks of :class:`warp_lattice.engine.controller.Controller`, in the same
float64 operations in the same order (the module is compiled without floating-point contraction, so no multiply-add is
fused: each product and sum is rounded as Python rounds it) and with the same counter-based draws
(:mod:`warp_lattice.engine.draws`): a world's l0, pad and kick come out bit for bit as the scalar controller's, on any
device.

One update is two launches around the host's fill probe: :func:`control_rules` applies the band and motion rules to
the iteration's statistics and, where a refilled lattice or the growth's is still, asks for the probe (``SI_PROBE``);
:func:`control_finish` takes the probe's answer and does the rest (the phase an equilibrium leads to, l0 >= 0, the
refill's progress, the pad's travel, the jam window). Both run in the iteration's graph, the probe's answer taken
to be "fills"; a world whose probe then says otherwise gets its saved rows back (:func:`control_restore`) and both
again with the answer.

Layout (columns of the per-world rows; ``CF``/``CI``: constants, ``SF``/``SI``: state):
- ``cf`` float64 (B, CF_COLUMNS): l0 step, v_eps, pad step, pad top and bottom, relax cap, jam net limit, 1 + refill
  growth, breaker min and span (in steps), kick fraction, growth and maximum (over l0), the lowering's follow
  ratio, the compression's depth, the growth's refill cap (over its first unfilled l0; 0: no growth refill), the
  relax's margin over its refill target (0: none); scene units per iteration;
- ``ci`` int64 (B, CI_COLUMNS): outlier allowance, compressions asked, jam window, minimum flips, refill stall
  (iterations), the switches (expansion off during the pad, lock after lowering, jam judged while the pad
  travels, refill, fill probe), the let-be level, the still test's allowance (-1: the largest speed's test), the
  switch of a settled refill going on past the band, the still allowance of the holds and the relaxes before the
  last, the switch of a let-be ending its phase's refill, and that of the fill check of every settled refill;
- ``key`` uint64 (B,): the draws' key;
- ``sf`` float64 (B, SF_COLUMNS): l0, pad height, l0 before compression, refill target, relax peak, l0 at the jam
  window's start, the highest l0 of the phase's run of lowering over the pressed height (-1: none), the l0 of the
  growth's first equilibrium that did not fill (0: none); scene units;
- ``si`` int64 (B, SI_COLUMNS): phase, compressions, lowered, iteration, relax peak iteration, refill settled, kick
  level, the window's raises, lowers and breakers, draws taken, this update's rule, events, equilibrium and pad
  travel flags, probe asked, the nodes above when the run of lowering began and those let be, the rule counters
  and the most nodes above the band in an iteration of the relax's refill;
- ``kick`` float64 (B, 2): this update's kick sigma (scene units per iteration) and seed.
"""

import warp as wp

from .draws import draw
from .rows import WS_ABOVE, WS_BELOW, WS_MOVING, WS_SPEED

wp.set_module_options({"fuse_fp": False, "enable_backward": False})

# typed constants only: a literal cast inside a branch may be hoisted by the code generator and read where that
# branch did not run
GROW, PAD_DOWN, PAD_HOLD, PAD_UP, RELAX, DONE = (wp.constant(wp.int64(k)) for k in range(6))

# public rule codes (warp_lattice.engine.control.RULES)
R_BREAKER, R_LOWER, R_RAISE, R_EXPAND, R_WAIT, R_EQUILIBRIUM, R_DONE, R_REFILL = (
    wp.constant(wp.int64(k)) for k in range(8))

# event bits, in the order of a scalar Decision's events
E_BEFORE, E_AFTER, E_COMPRESSION, E_KICK = (wp.constant(wp.int64(1 << k)) for k in range(4))
I0, I1, I2 = (wp.constant(wp.int64(k)) for k in range(3))
SETTLED_CHECK_EVERY, SETTLED_CHECK_LAST = wp.constant(wp.int64(1)), wp.constant(wp.int64(2))
"""Column CI_SETTLED_CHECK (rule 12): 0 off, the fill check of a settled refill in every relax, in the last only."""
F0, HALF, ONE = wp.constant(wp.float64(0.0)), wp.constant(wp.float64(0.5)), wp.constant(wp.float64(1.0))
NONE = wp.constant(wp.float64(-1.0))

CF_STEP, CF_V_EPS, CF_PAD_STEP, CF_PAD_TOP, CF_PAD_BOTTOM, CF_RELAX_CAP, CF_NET_LIMIT, CF_GROWTH1, CF_BREAK_MIN, \
    CF_BREAK_SPAN, CF_KICK, CF_KICK_GROWTH, CF_KICK_MAX, CF_FOLLOW, CF_DEPTH, CF_GROW_CAP, CF_OVER = (
        wp.constant(k) for k in range(17))
CF_COLUMNS = 17

CI_ALLOW, CI_COUNT, CI_WINDOW, CI_FLIPS, CI_STALL, CI_NO_PAD_EXPAND, CI_LOCK, CI_JAM_TRAVEL, CI_REFILL, \
    CI_PROBE, CI_LET_BE_LEVEL, CI_STILL, CI_PAST_BAND, CI_STILL_BETWEEN, CI_LET_BE_HOLDS, CI_SETTLED_CHECK = (
        wp.constant(k) for k in range(16))
CI_COLUMNS = 16

SF_L0, SF_PAD, SF_L0_BEFORE, SF_TARGET, SF_PEAK, SF_WINDOW_L0, SF_LOWER_FROM, SF_GROW_FROM = (
    wp.constant(k) for k in range(8))
SF_COLUMNS = 8

SI_PHASE, SI_COMPRESSIONS, SI_LOWERED, SI_ITERATION, SI_PEAK_IT, SI_SETTLED, SI_KICK_LEVEL, SI_W_RAISES, \
    SI_W_LOWERS, SI_W_BREAKERS, SI_DRAWS, SI_RULE, SI_EVENTS, SI_EQUILIBRIUM, SI_TRAVEL, SI_PROBE, \
    SI_LOWER_ABOVE, SI_LET_BE = (wp.constant(k) for k in range(18))
# rule counters (warp_lattice.engine.controller.ControllerCounters)
SI_C_BREAKER, SI_C_LOWER, SI_C_RAISE, SI_C_EXPAND, SI_C_CAPPED, SI_C_REFILL, SI_C_FILL_CHECKS, SI_C_WAIT, \
    SI_C_EQUILIBRIUM, SI_C_JAM_KICKS, SI_C_FUTILE = (wp.constant(18 + k) for k in range(11))
# failure mode 7: the nodes below the band let be, its counter, and the most nodes above and below the band (beyond
# the allowance) in an iteration of this jam window
SI_LET_BE_LOW, SI_C_LET_BE, SI_W_ABOVE, SI_W_BELOW = (wp.constant(29 + k) for k in range(4))
# failure mode 8: the growth's fill checks that found its still lattice short of the envelope
SI_C_GROW_CHECKS = wp.constant(33)
# failure mode 9: the most nodes above the band (beyond the allowance) in an iteration of this relax's refill, and the
# settled refills that went on past the band
SI_REFILL_ABOVE, SI_C_PAST_BAND = wp.constant(34), wp.constant(35)
# failure mode 11: the rises a relax held at its refill's target
SI_C_HELD = wp.constant(36)
SI_COLUMNS = 37

KICK_SEEDS = wp.constant(wp.float64(2**31 - 2))


@wp.func
def enter(si: wp.array2d(dtype=wp.int64), sf: wp.array2d(dtype=wp.float64), w: int, phase: wp.int64):
    """The scalar ``Controller._enter``: a new phase, the lowering lock off; relax starts its refill."""
    si[w, SI_PHASE] = phase
    si[w, SI_LOWERED] = I0
    sf[w, SF_LOWER_FROM] = NONE
    si[w, SI_LET_BE] = I0
    si[w, SI_LET_BE_LOW] = I0
    if phase == RELAX:
        sf[w, SF_TARGET] = sf[w, SF_L0_BEFORE]
        sf[w, SF_PEAK] = sf[w, SF_L0]
        si[w, SI_PEAK_IT] = si[w, SI_ITERATION]
        si[w, SI_SETTLED] = I0
        si[w, SI_REFILL_ABOVE] = I0


@wp.func
def pressed_height(cf: wp.array2d(dtype=wp.float64), sf: wp.array2d(dtype=wp.float64), w: int, phase: wp.int64):
    """The scalar ``Controller._pressed_height``: the height left under the pad over the full height."""
    h = ONE
    if phase == PAD_DOWN:
        span = cf[w, CF_PAD_TOP] - cf[w, CF_PAD_BOTTOM]
        if span > F0:
            h = ONE - cf[w, CF_DEPTH] * ((cf[w, CF_PAD_TOP] - sf[w, SF_PAD]) / span)
    elif phase == PAD_HOLD or phase == PAD_UP:
        h = ONE - cf[w, CF_DEPTH]
    return h


@wp.func
def below_relax_cap(cf: wp.array2d(dtype=wp.float64), sf: wp.array2d(dtype=wp.float64), w: int, x: wp.float64):
    """Whether ``x`` is below the relax cap, relax_l0_cap times l0_before (always, where the cap is off)."""
    return cf[w, CF_RELAX_CAP] <= F0 or x < cf[w, CF_RELAX_CAP] * sf[w, SF_L0_BEFORE]


@wp.func
def relax_capped(cf: wp.array2d(dtype=wp.float64), sf: wp.array2d(dtype=wp.float64), w: int, x: wp.float64):
    """``x``, at most the relax cap where it is on."""
    capped = x
    if cf[w, CF_RELAX_CAP] > F0:
        capped = wp.min(x, cf[w, CF_RELAX_CAP] * sf[w, SF_L0_BEFORE])
    return capped


@wp.func
def moving(cf: wp.array2d(dtype=wp.float64), ci: wp.array2d(dtype=wp.int64), stats: wp.array2d(dtype=wp.int32),
           si: wp.array2d(dtype=wp.int64), w: int):
    """Whether world w's lattice still moves: more nodes than its still allowance (the between one in a hold and in
    a relax before the last) moved at v_eps or faster (``WS_MOVING``), or, without an allowance (-1), its largest
    move (float32 bits) was v_eps or more."""
    allow = ci[w, CI_STILL]
    phase = si[w, SI_PHASE]
    if phase == PAD_HOLD or (phase == RELAX and si[w, SI_COMPRESSIONS] < ci[w, CI_COUNT]):
        allow = ci[w, CI_STILL_BETWEEN]
    if allow >= I0:
        return wp.int64(stats[w, WS_MOVING]) > allow
    return wp.float64(wp.cast(stats[w, WS_SPEED], wp.float32)) >= cf[w, CF_V_EPS]


@wp.kernel
def control_rules(cf: wp.array2d(dtype=wp.float64), ci: wp.array2d(dtype=wp.int64), key: wp.array(dtype=wp.uint64),
                  stats: wp.array2d(dtype=wp.int32), sf: wp.array2d(dtype=wp.float64), si: wp.array2d(dtype=wp.int64),
                  kick: wp.array2d(dtype=wp.float64), mask: wp.array(dtype=wp.int32)):
    """The band and motion rules on one iteration's statistics (the first half of the scalar ``update``), for the
    worlds with ``mask[w]``."""
    w = wp.tid()
    if mask[w] == 0:
        return
    zero = I0
    one = I1
    si[w, SI_EVENTS] = zero
    si[w, SI_EQUILIBRIUM] = zero
    si[w, SI_PROBE] = zero
    kick[w, 0] = F0
    kick[w, 1] = F0
    phase = si[w, SI_PHASE]
    if phase == DONE:
        si[w, SI_RULE] = R_DONE
        si[w, SI_TRAVEL] = zero
        return
    step = cf[w, CF_STEP]
    si[w, SI_ITERATION] = si[w, SI_ITERATION] + one
    travel = zero
    if phase == PAD_DOWN or phase == PAD_UP:
        travel = one
    si[w, SI_TRAVEL] = travel
    allow = ci[w, CI_ALLOW]
    below = wp.int64(stats[w, WS_BELOW]) - allow
    low = below > si[w, SI_LET_BE_LOW]
    above = wp.int64(stats[w, WS_ABOVE]) - allow
    high = above > si[w, SI_LET_BE]
    si[w, SI_W_ABOVE] = wp.max(si[w, SI_W_ABOVE], above)
    si[w, SI_W_BELOW] = wp.max(si[w, SI_W_BELOW], below)
    if phase == RELAX and si[w, SI_SETTLED] == zero:
        si[w, SI_REFILL_ABOVE] = wp.max(si[w, SI_REFILL_ABOVE], above)
    l0 = sf[w, SF_L0]
    ceiling = NONE  # failure mode 11: no rise past it in a relax
    if phase == RELAX and cf[w, CF_OVER] > F0:
        ceiling = sf[w, SF_TARGET] * (ONE + cf[w, CF_OVER])
    rule = R_WAIT
    if low and high:
        rule = R_BREAKER
        n = si[w, SI_DRAWS]
        u = draw(key[w], n)
        sign = draw(key[w], n + one)
        si[w, SI_DRAWS] = n + I2
        size = (cf[w, CF_BREAK_MIN] + cf[w, CF_BREAK_SPAN] * u) * step
        if sign >= HALF:
            l0 = l0 - size
        elif ceiling >= F0 and l0 + size > ceiling:
            si[w, SI_C_HELD] = si[w, SI_C_HELD] + one
        else:
            l0 = l0 + size
        si[w, SI_C_BREAKER] = si[w, SI_C_BREAKER] + one
        si[w, SI_W_BREAKERS] = si[w, SI_W_BREAKERS] + one
    elif high:
        rule = R_LOWER
        judged = cf[w, CF_FOLLOW] > F0
        height = pressed_height(cf, sf, w, phase)
        if judged and (sf[w, SF_LOWER_FROM] < F0 or above < si[w, SI_LOWER_ABOVE]):
            sf[w, SF_LOWER_FROM] = l0 / height
            si[w, SI_LOWER_ABOVE] = above
        elif judged:  # judged from the highest l0 of the run (the refill may have raised it since)
            sf[w, SF_LOWER_FROM] = wp.max(sf[w, SF_LOWER_FROM], l0 / height)
        l0 = l0 - step
        si[w, SI_LOWERED] = one
        si[w, SI_C_LOWER] = si[w, SI_C_LOWER] + one
        si[w, SI_W_LOWERS] = si[w, SI_W_LOWERS] + one
        if judged and l0 / height * cf[w, CF_FOLLOW] < sf[w, SF_LOWER_FROM]:  # futile: the lattice shrinks with l0
            si[w, SI_LET_BE] = above
            si[w, SI_LOWERED] = zero  # nor does a futile lowering lock expansion
            si[w, SI_C_FUTILE] = si[w, SI_C_FUTILE] + one
    elif low and ceiling >= F0 and l0 + step > ceiling:  # held; a still lattice's nodes below are let be
        si[w, SI_C_HELD] = si[w, SI_C_HELD] + one
        si[w, SI_C_WAIT] = si[w, SI_C_WAIT] + one
        if not moving(cf, ci, stats, si, w):
            si[w, SI_LET_BE_LOW] = below
    elif low:
        rule = R_RAISE
        l0 = l0 + step
        si[w, SI_C_RAISE] = si[w, SI_C_RAISE] + one
        si[w, SI_W_RAISES] = si[w, SI_W_RAISES] + one
    elif (phase == RELAX or phase == GROW) and ci[w, CI_REFILL] != zero and l0 < sf[w, SF_TARGET]:
        rule = R_REFILL
        l0 = wp.min(l0 + step, sf[w, SF_TARGET])
        si[w, SI_C_REFILL] = si[w, SI_C_REFILL] + one
        si[w, SI_W_RAISES] = si[w, SI_W_RAISES] + one
    elif moving(cf, ci, stats, si, w):
        pad_lock = (phase == PAD_DOWN or phase == PAD_HOLD or phase == PAD_UP) and (
            ci[w, CI_NO_PAD_EXPAND] != zero)
        if pad_lock or (ci[w, CI_LOCK] != zero and si[w, SI_LOWERED] != zero):
            si[w, SI_C_WAIT] = si[w, SI_C_WAIT] + one
        elif phase == RELAX and ((cf[w, CF_RELAX_CAP] > F0 and (
                l0 + step > cf[w, CF_RELAX_CAP] * sf[w, SF_L0_BEFORE])) or (ceiling >= F0 and l0 + step > ceiling)):
            si[w, SI_C_CAPPED] = si[w, SI_C_CAPPED] + one
        else:
            rule = R_EXPAND
            l0 = l0 + step
            si[w, SI_C_EXPAND] = si[w, SI_C_EXPAND] + one
    else:
        rule = R_EQUILIBRIUM
        si[w, SI_C_EQUILIBRIUM] = si[w, SI_C_EQUILIBRIUM] + one
        si[w, SI_EQUILIBRIUM] = one
        if phase == RELAX and ci[w, CI_REFILL] != zero and ci[w, CI_PROBE] != zero:
            if si[w, SI_SETTLED] == zero:  # a refill whose target may still rise
                if below_relax_cap(cf, sf, w, sf[w, SF_TARGET]):
                    si[w, SI_PROBE] = one
            elif (ci[w, CI_PAST_BAND] != zero and si[w, SI_REFILL_ABOVE] > si[w, SI_LET_BE]) or (
                    cf[w, CF_OVER] > F0 or ci[w, CI_SETTLED_CHECK] == SETTLED_CHECK_EVERY or (
                        ci[w, CI_SETTLED_CHECK] == SETTLED_CHECK_LAST and si[w, SI_COMPRESSIONS] >= ci[w, CI_COUNT])):
                # failure mode 9: a refill the band settled, with band nodes to let be (with rule 11 or 12, any
                # settled refill: its relax does not end unchecked; rule 12 in the last relax only: that one's)
                if below_relax_cap(cf, sf, w, l0):
                    si[w, SI_PROBE] = one
        elif phase == GROW and ci[w, CI_REFILL] != zero and ci[w, CI_PROBE] != zero and (
                si[w, SI_SETTLED] == zero) and cf[w, CF_GROW_CAP] > F0:
            if sf[w, SF_GROW_FROM] <= F0 or sf[w, SF_TARGET] < cf[w, CF_GROW_CAP] * sf[w, SF_GROW_FROM]:
                si[w, SI_PROBE] = one
    si[w, SI_RULE] = rule
    sf[w, SF_L0] = l0


@wp.kernel
def control_finish(cf: wp.array2d(dtype=wp.float64), ci: wp.array2d(dtype=wp.int64), key: wp.array(dtype=wp.uint64),
                   fills: wp.array(dtype=wp.int32), sf: wp.array2d(dtype=wp.float64),
                   si: wp.array2d(dtype=wp.int64), kick: wp.array2d(dtype=wp.float64), mask: wp.array(dtype=wp.int32)):
    """The rest of the scalar ``update`` after the fill probe (``fills[w]``: 1 the still lattice fills its envelope,
    read only where ``control_rules`` asked), for the worlds with ``mask[w]``."""
    w = wp.tid()
    if mask[w] == 0:
        return
    zero = I0
    one = I1
    if si[w, SI_RULE] == R_DONE:
        return
    phase = si[w, SI_PHASE]
    events = zero
    it = si[w, SI_ITERATION]
    if si[w, SI_EQUILIBRIUM] != zero:
        if phase == GROW and si[w, SI_PROBE] != zero and fills[w] == 0:  # failure mode 8: the growth grows on
            base = sf[w, SF_TARGET]
            if sf[w, SF_GROW_FROM] <= F0:
                base = sf[w, SF_L0]
                sf[w, SF_GROW_FROM] = base
                sf[w, SF_PEAK] = base
                si[w, SI_PEAK_IT] = it
            sf[w, SF_TARGET] = wp.min(base * cf[w, CF_GROWTH1], cf[w, CF_GROW_CAP] * sf[w, SF_GROW_FROM])
            si[w, SI_C_GROW_CHECKS] = si[w, SI_C_GROW_CHECKS] + one
        elif phase == GROW:
            sf[w, SF_L0_BEFORE] = sf[w, SF_L0]
            events = events | E_BEFORE
            if ci[w, CI_COUNT] == zero:
                events = events | E_AFTER
                enter(si, sf, w, DONE)
            else:
                enter(si, sf, w, PAD_DOWN)
        elif phase == PAD_HOLD:
            enter(si, sf, w, PAD_UP)
        elif phase == RELAX:
            more = False
            if si[w, SI_PROBE] != zero and fills[w] == 0 and si[w, SI_SETTLED] != zero:
                # failure mode 9: the band held the refill short of the envelope: its nodes are let be, and the
                # refill aims at the before-compression l0 again (or 1 + refill_growth past this l0)
                here = sf[w, SF_L0]
                si[w, SI_LET_BE] = wp.max(si[w, SI_LET_BE], si[w, SI_REFILL_ABOVE])
                si[w, SI_SETTLED] = zero
                sf[w, SF_PEAK] = here
                si[w, SI_PEAK_IT] = it
                sf[w, SF_TARGET] = relax_capped(cf, sf, w, wp.max(sf[w, SF_L0_BEFORE], here * cf[w, CF_GROWTH1]))
                si[w, SI_C_PAST_BAND] = si[w, SI_C_PAST_BAND] + one
                more = True
            elif si[w, SI_PROBE] != zero and fills[w] == 0:
                sf[w, SF_TARGET] = relax_capped(cf, sf, w, sf[w, SF_TARGET] * cf[w, CF_GROWTH1])
                si[w, SI_C_FILL_CHECKS] = si[w, SI_C_FILL_CHECKS] + one
                more = True
            if not more:
                if si[w, SI_COMPRESSIONS] >= ci[w, CI_COUNT]:
                    events = events | E_AFTER
                    enter(si, sf, w, DONE)
                else:
                    enter(si, sf, w, PAD_DOWN)
    l0 = wp.max(sf[w, SF_L0], F0)
    sf[w, SF_L0] = l0
    refilling = si[w, SI_PHASE] == RELAX or (si[w, SI_PHASE] == GROW and sf[w, SF_GROW_FROM] > F0)
    if refilling and si[w, SI_SETTLED] == zero:  # the refill's progress
        if l0 > sf[w, SF_PEAK]:
            sf[w, SF_PEAK] = l0
            si[w, SI_PEAK_IT] = it
        elif l0 < sf[w, SF_TARGET] and it - si[w, SI_PEAK_IT] >= ci[w, CI_STALL]:
            si[w, SI_SETTLED] = one
            sf[w, SF_TARGET] = l0
    if si[w, SI_TRAVEL] != zero:  # the pad moves after the rules judged the iteration it was used in
        if si[w, SI_PHASE] == PAD_DOWN:
            pad = wp.max(sf[w, SF_PAD] - cf[w, CF_PAD_STEP], cf[w, CF_PAD_BOTTOM])
            sf[w, SF_PAD] = pad
            if pad <= cf[w, CF_PAD_BOTTOM]:
                enter(si, sf, w, PAD_HOLD)
        elif si[w, SI_PHASE] == PAD_UP:
            pad = wp.min(sf[w, SF_PAD] + cf[w, CF_PAD_STEP], cf[w, CF_PAD_TOP])
            sf[w, SF_PAD] = pad
            if pad >= cf[w, CF_PAD_TOP]:
                si[w, SI_COMPRESSIONS] = si[w, SI_COMPRESSIONS] + one
                events = events | E_COMPRESSION
                enter(si, sf, w, RELAX)
    window = ci[w, CI_WINDOW]
    if it % window == zero:  # the jam detector, at the end of a window
        phase = si[w, SI_PHASE]
        net = wp.abs(l0 - sf[w, SF_WINDOW_L0])
        raises = si[w, SI_W_RAISES]
        lowers = si[w, SI_W_LOWERS]
        breakers = si[w, SI_W_BREAKERS]
        most_above = si[w, SI_W_ABOVE]
        most_below = si[w, SI_W_BELOW]
        si[w, SI_W_ABOVE] = zero
        si[w, SI_W_BELOW] = zero
        si[w, SI_W_RAISES] = zero
        si[w, SI_W_LOWERS] = zero
        si[w, SI_W_BREAKERS] = zero
        sf[w, SF_WINDOW_L0] = l0
        if not ((phase == PAD_DOWN or phase == PAD_UP) and ci[w, CI_JAM_TRAVEL] == zero):
            flips = ci[w, CI_FLIPS]
            alternating = raises >= flips and lowers >= flips and net <= cf[w, CF_NET_LIMIT]
            level = si[w, SI_KICK_LEVEL]
            give_up = ci[w, CI_LET_BE_LEVEL]
            if (alternating or breakers >= flips) and give_up > zero and level >= give_up:
                # failure mode 7: the kicks did not free it; its nodes outside the band are let be
                si[w, SI_LET_BE] = wp.max(si[w, SI_LET_BE], most_above)
                si[w, SI_LET_BE_LOW] = wp.max(si[w, SI_LET_BE_LOW], most_below)
                si[w, SI_C_LET_BE] = si[w, SI_C_LET_BE] + one
                if ci[w, CI_LET_BE_HOLDS] != zero and (phase == RELAX or phase == GROW):  # the refill ends here
                    sf[w, SF_TARGET] = wp.min(sf[w, SF_TARGET], l0)
                    si[w, SI_SETTLED] = one
            elif alternating or breakers >= flips:
                fraction = cf[w, CF_KICK]
                k = zero
                while k < level:
                    if fraction >= cf[w, CF_KICK_MAX]:
                        break
                    fraction = fraction * cf[w, CF_KICK_GROWTH]
                    k = k + one
                fraction = wp.min(fraction, cf[w, CF_KICK_MAX])
                si[w, SI_KICK_LEVEL] = level + one
                si[w, SI_C_JAM_KICKS] = si[w, SI_C_JAM_KICKS] + one
                n = si[w, SI_DRAWS]
                u = draw(key[w], n)
                si[w, SI_DRAWS] = n + one
                sigma = fraction * l0
                kick[w, 0] = sigma
                kick[w, 1] = wp.float64(I1 + wp.int64(u * KICK_SEEDS))
                if sigma > F0:
                    events = events | E_KICK
            elif level > zero:
                si[w, SI_KICK_LEVEL] = level - one
    si[w, SI_EVENTS] = events


@wp.kernel
def control_restore(mask: wp.array(dtype=wp.int32), sf_saved: wp.array2d(dtype=wp.float64),
                    si_saved: wp.array2d(dtype=wp.int64), sf: wp.array2d(dtype=wp.float64),
                    si: wp.array2d(dtype=wp.int64)):
    """The rows of the worlds with ``mask[w]`` as they were saved (before an update that is done again)."""
    w = wp.tid()
    if mask[w] == 0:
        return
    for c in range(sf.shape[1]):
        sf[w, c] = sf_saved[w, c]
    for c in range(si.shape[1]):
        si[w, c] = si_saved[w, c]
