"""Iterations resident on the device: what the host computes between two iterations, as kernels, so that many
iterations run as one loop of a captured graph (``wp.capture_while``) until something needs the host.

:func:`world_inputs` writes an iteration's per-world row (``wf``) from the controllers' rows, and
:func:`resident_next`, after the iteration and its controllers' update, carries the candidate lists' state forward
and decides whether the next iteration may run without the host: the same float64 operations, in the same order, as
the host's (``Stepper._set_inputs``, ``CandidateLists.measured`` and ``covers``), so the lattices are bit for bit
those of the iterations the host drives.

Layouts:
- ``rc`` float64 (B, RC_COLUMNS): per world, c_D, the attraction ratio, the mean valence's guard, the damping, the
  strut test's ratio (< 0: none), the springs' look-ahead, the compression's mode (1: the envelope contracts), the
  contracted mode's pad ceiling and rest height, the node count;
- ``lists`` float64 (B, RL_COLUMNS): per world, the candidate list's validity (1/0), the D it was built at, its skin,
  the last measured drift and the last two iterations' largest moves;
- ``used`` float64 (B, RU_COLUMNS): what the last iteration used: l0, the pad height, the inset, D, and the phase
  code before its update;
- ``loop`` int64 (LOOP_COLUMNS,): the iteration, the first iteration the host must see (the loop stops after it),
  and why the loop stopped (bits ``STOP_*``); ``go`` int32 (1,): the loop's condition.
"""

import warp as wp

from .control import DONE, SF_L0, SF_PAD, SI_EVENTS, SI_PHASE, SI_PROBE
from .rows import (
    WF_DAMPING,
    WF_INSET,
    WF_K,
    WF_KA,
    WF_L0,
    WF_LOOK_AHEAD,
    WF_PAD,
    WF_STRUT,
    WF_STRUT_FADE,
    WF_THRESHOLD,
    WS_DEGREE_SUM,
    WS_DRIFT,
    WS_SPEED,
)

wp.set_module_options({"fuse_fp": False})  # every product and sum rounded as the host rounds it

RC_C_D, RC_RATIO, RC_MIN_MV, RC_DAMPING, RC_STRUT, RC_LOOK, RC_CONTRACT, RC_CEILING, RC_REST, RC_NODES = (
    wp.constant(k) for k in range(10))
RC_STRUT_FADE = wp.constant(10)
RC_COLUMNS = 11
RL_VALID, RL_THRESHOLD, RL_SKIN, RL_DRIFT, RL_S_LAST, RL_S_PREV = (wp.constant(k) for k in range(6))
RL_COLUMNS = 6
RU_L0, RU_PAD, RU_INSET, RU_THRESHOLD, RU_PHASE = (wp.constant(k) for k in range(5))
RU_COLUMNS = 5
LOOP_IT, LOOP_DUE, LOOP_STOP = (wp.constant(k) for k in range(3))
LOOP_COLUMNS = 3
STOP_DUE, STOP_EVENT, STOP_LIST, STOP_OVERFLOW = (wp.constant(wp.int64(1 << k)) for k in range(4))
"""Why a resident loop stopped: the host's schedule reached; a world's event, end, probe or kick; a world's candidate
list no longer covers the next iteration; a valence sum that wrapped."""
STOP_NAMES = ("due", "event", "list", "overflow")
"""The names of the ``STOP_*`` bits, lowest first."""

F0 = wp.constant(wp.float64(0.0))
F1 = wp.constant(wp.float64(1.0))
F2 = wp.constant(wp.float64(2.0))
M1 = wp.constant(wp.float64(-1.0))


@wp.kernel
def world_inputs(sf: wp.array2d(dtype=wp.float64), si: wp.array2d(dtype=wp.int64),
                 mean_valence: wp.array(dtype=wp.float64), rc: wp.array2d(dtype=wp.float64),
                 wf: wp.array2d(dtype=wp.float32), used: wp.array2d(dtype=wp.float64)):
    """World w's row of this iteration from its controller's l0 and pad and its last mean valence: D = c_D l0,
    k = 1 / max(mean valence, guard), k_a = ratio k, the pad height and inset of the compression's mode."""
    w = wp.tid()
    l0 = sf[w, SF_L0]
    pad = sf[w, SF_PAD]
    inset = F0
    if rc[w, RC_CONTRACT] > F0:
        inset = wp.max(rc[w, RC_REST] - pad, F0)
        pad = rc[w, RC_CEILING]
    threshold = rc[w, RC_C_D] * l0
    k = F1 / wp.max(mean_valence[w], rc[w, RC_MIN_MV])
    strut = M1
    fade = M1
    if rc[w, RC_STRUT] >= F0:
        strut = rc[w, RC_STRUT] * l0
        fade = rc[w, RC_STRUT] * rc[w, RC_STRUT_FADE] * l0
    wf[w, WF_L0] = wp.float32(l0)
    wf[w, WF_THRESHOLD] = wp.float32(threshold)
    wf[w, WF_K] = wp.float32(k)
    wf[w, WF_KA] = wp.float32(rc[w, RC_RATIO] * k)
    wf[w, WF_PAD] = wp.float32(pad)
    wf[w, WF_DAMPING] = wp.float32(rc[w, RC_DAMPING])
    wf[w, WF_STRUT] = wp.float32(strut)
    wf[w, WF_INSET] = wp.float32(inset)
    wf[w, WF_LOOK_AHEAD] = wp.float32(rc[w, RC_LOOK])
    wf[w, WF_STRUT_FADE] = wp.float32(fade)
    used[w, RU_L0] = l0
    used[w, RU_PAD] = pad
    used[w, RU_INSET] = inset
    used[w, RU_THRESHOLD] = threshold
    used[w, RU_PHASE] = wp.float64(si[w, SI_PHASE])


@wp.kernel
def resident_next(stats: wp.array2d(dtype=wp.int32), sf: wp.array2d(dtype=wp.float64),
                  si: wp.array2d(dtype=wp.int64), kick: wp.array2d(dtype=wp.float64),
                  rc: wp.array2d(dtype=wp.float64), active: wp.array(dtype=wp.int32),
                  mean_valence: wp.array(dtype=wp.float64), lists: wp.array2d(dtype=wp.float64),
                  loop: wp.array(dtype=wp.int64), go: wp.array(dtype=wp.int32)):
    """After an iteration and its update, per active world: the next mean valence, the list's measured drift and
    moves, and whether the next iteration may run here (the host's quiet test and the list's cover); thread 0 counts
    the iteration. Any reason to stop clears ``go`` and sets its bit in ``loop[LOOP_STOP]``."""
    w = wp.tid()
    if w == 0:
        it = loop[LOOP_IT] + wp.int64(1)
        loop[LOOP_IT] = it
        if it >= loop[LOOP_DUE]:
            go[0] = 0
            wp.atomic_or(loop, LOOP_STOP, STOP_DUE)
    if active[w] == 0:
        return
    degree = stats[w, WS_DEGREE_SUM]
    if degree < 0:
        go[0] = 0
        wp.atomic_or(loop, LOOP_STOP, STOP_OVERFLOW)
        return
    mean_valence[w] = F2 * wp.float64(degree // 2) / rc[w, RC_NODES]
    speed = wp.float64(wp.cast(stats[w, WS_SPEED], wp.float32))
    lists[w, RL_DRIFT] = wp.float64(wp.cast(stats[w, WS_DRIFT], wp.float32))
    lists[w, RL_S_PREV] = lists[w, RL_S_LAST]
    lists[w, RL_S_LAST] = speed
    if si[w, SI_EVENTS] != wp.int64(0) or si[w, SI_PHASE] == DONE or si[w, SI_PROBE] != wp.int64(0) or (
            kick[w, 0] > F0):
        go[0] = 0
        wp.atomic_or(loop, LOOP_STOP, STOP_EVENT)
    damping = rc[w, RC_DAMPING]
    bound = lists[w, RL_DRIFT] + (F1 + damping) * lists[w, RL_S_LAST] + damping * lists[w, RL_S_PREV]
    threshold = rc[w, RC_C_D] * sf[w, SF_L0]
    covered = lists[w, RL_VALID] > F0 and (F2 * bound + (threshold - lists[w, RL_THRESHOLD]) <= lists[w, RL_SKIN])
    if not covered:
        go[0] = 0
        wp.atomic_or(loop, LOOP_STOP, STOP_LIST)
