"""Iterations resident on the device: what the host computes between two iterations, as kernels, so that many
iterations run as one loop of a captured graph (``wp.capture_while``) until something needs the host.

:func:`world_inputs` writes an iteration's per-world row (``wf``) from the controllers' rows; :func:`list_need` and
:func:`list_plan` decide which worlds rebuild their candidate lists before the iteration's springs (and whether the
slots are sorted first), :func:`list_built` checks the rebuild's buffer; :func:`resident_next`, after the iteration
and its controllers' update, carries the lists' state forward and decides whether the next iteration may run
without the host. A kernel of the worlds runs a thread a world (one thread looping over hundreds of worlds would
wait out each world's loads in turn). The same float64 operations, in the same order, as the host's
(``Stepper._set_inputs``, ``CandidateLists.ensure``, ``measured`` and ``covers``), so the lattices are bit for bit
those of the iterations the host drives.

Layouts:
- ``rc`` float64 (B, RC_COLUMNS): per world, c_D, the attraction ratio, the mean valence's guard, the damping, the
  strut test's ratio (< 0: none), the springs' look-ahead, the compression's mode (1: the envelope contracts), the
  contracted mode's pad ceiling and rest height, the node count, the strut fade, the list's skin (a fraction) and
  half the node spacing;
- ``lists`` float64 (B, RL_COLUMNS): per world, the candidate list's validity (1/0), the D it was built at, its skin,
  the last measured drift and the last two iterations' largest moves;
- ``used`` float64 (B, RU_COLUMNS): what the last iteration used: l0, the pad height, the inset, D, and the phase
  code before its update;
- ``loop`` int64 (LOOP_COLUMNS,): the iteration, the first iteration the host must see (the loop stops after it),
  why the loop stopped (bits ``STOP_*``), and the list builds and slot reorders so far; ``go`` int32 (1,): the loop's
  condition; ``build``, ``reorder``, ``ok`` int32 (1,): this iteration rebuilds lists, reorders the slots first, goes
  on past its lists (the conditions of its branches).
"""

import warp as wp

from .control import DONE, E_AFTER, E_BEFORE, SF_L0, SF_PAD, SI_EVENTS, SI_PHASE, SI_PROBE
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

# every product and sum rounded as the host rounds it; no gradients are taken: no adjoint code
wp.set_module_options({"fuse_fp": False, "enable_backward": False})

RC_C_D, RC_RATIO, RC_MIN_MV, RC_DAMPING, RC_STRUT, RC_LOOK, RC_CONTRACT, RC_CEILING, RC_REST, RC_NODES = (
    wp.constant(k) for k in range(10))
RC_STRUT_FADE, RC_SKIN, RC_HALF_SPACING = (wp.constant(k) for k in range(10, 13))
RC_COLUMNS = 13
RL_VALID, RL_THRESHOLD, RL_SKIN, RL_DRIFT, RL_S_LAST, RL_S_PREV = (wp.constant(k) for k in range(6))
RL_COLUMNS = 6
RU_L0, RU_PAD, RU_INSET, RU_THRESHOLD, RU_PHASE = (wp.constant(k) for k in range(5))
RU_COLUMNS = 5
LOOP_IT, LOOP_DUE, LOOP_STOP, LOOP_BUILDS, LOOP_REORDERS = (wp.constant(k) for k in range(5))
LOOP_COLUMNS = 5
STOP_DUE, STOP_EVENT, STOP_LIST, STOP_OVERFLOW = (wp.constant(wp.int64(1 << k)) for k in range(4))
"""Why a resident loop stopped: the host's schedule reached; a world's event, end, probe or kick; a candidate list
the loop could not rebuild (its buffer must grow, or the device cannot rebuild it inside a captured loop); a valence
sum that wrapped."""
WAKE_EVENTS = wp.constant(wp.int64(E_BEFORE.value | E_AFTER.value))
"""The controllers' events the host acts on: a state to record (a kick stops the loop by its own row; the end of
a compression and a jam kick's event need nothing of the host)."""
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


@wp.func
def list_reach(rc: wp.array2d(dtype=wp.float64), sf: wp.array2d(dtype=wp.float64), w: int):
    """World w's (D = c_D l0, the skin of a list built at it): ``CandidateLists.ensure``'s float64 operations."""
    threshold = rc[w, RC_C_D] * sf[w, SF_L0]
    return threshold, rc[w, RC_SKIN] * wp.max(threshold, rc[w, RC_HALF_SPACING])


@wp.kernel
def list_need(sf: wp.array2d(dtype=wp.float64), rc: wp.array2d(dtype=wp.float64), active: wp.array(dtype=wp.int32),
              lists: wp.array2d(dtype=wp.float64), rebuild_here: int, rebuild: wp.array(dtype=wp.int32),
              radius: wp.array(dtype=wp.float32), counts: wp.array(dtype=wp.int32),
              widest: wp.array(dtype=wp.float64)):
    """Before an iteration's springs, per world: an active world whose list may miss a pair within this iteration's
    D rebuilds it at radius D + skin (``CandidateLists.ensure``'s test and radius; written where the device rebuilds
    inside the loop); ``counts`` gains the running worlds (0) and those that rebuild (1), ``widest`` takes the
    largest cell a slot sort would use (``CandidateLists.cell`` of the radius; a maximum, so in any order the same).
    :func:`list_plan` reads and clears them."""
    w = wp.tid()
    rebuild[w] = 0
    if active[w] == 0:
        return
    wp.atomic_add(counts, 0, 1)
    damping = rc[w, RC_DAMPING]
    bound = lists[w, RL_DRIFT] + (F1 + damping) * lists[w, RL_S_LAST] + damping * lists[w, RL_S_PREV]
    threshold, skin = list_reach(rc, sf, w)
    wp.atomic_max(widest, 0, wp.max(threshold + skin, rc[w, RC_HALF_SPACING]))
    covered = lists[w, RL_VALID] > F0 and (F2 * bound + (threshold - lists[w, RL_THRESHOLD]) <= lists[w, RL_SKIN])
    if covered:
        return
    rebuild[w] = 1
    wp.atomic_add(counts, 1, 1)
    if rebuild_here != 0:
        radius[w] = wp.float32(threshold + skin)
        lists[w, RL_THRESHOLD] = threshold
        lists[w, RL_SKIN] = skin


@wp.kernel
def list_plan(counts: wp.array(dtype=wp.int32), widest: wp.array(dtype=wp.float64), worlds: int, rebuild_here: int,
              reorder_every: int, loop: wp.array(dtype=wp.int64), build: wp.array(dtype=wp.int32),
              reorder: wp.array(dtype=wp.int32), ok: wp.array(dtype=wp.int32), go: wp.array(dtype=wp.int32),
              extent_x: wp.float64, extent_y: wp.float64, extent_z: wp.float64,
              sort_inv_cell: wp.array(dtype=wp.float32), sort_dims: wp.array(dtype=wp.int32)):
    """After :func:`list_need` (one thread): whether this iteration rebuilds lists, and whether the slots are sorted
    first (where all running worlds rebuild at a build count that ``reorder_every`` divides, in cells of the widest
    radius: the host's ``CandidateLists.reorder`` width and ``slot_grid_dims`` over the ``extent``).
    ``rebuild_here`` 0 (the device cannot rebuild inside the loop): a needed rebuild stops the loop inside this
    iteration, which the host then ends."""
    running = counts[0]
    need = counts[1]
    cell = widest[0]
    counts[0] = 0
    counts[1] = 0
    widest[0] = F0
    ok[0] = 1
    build[0] = 0
    reorder[0] = 0
    if need == 0:
        return
    if rebuild_here == 0:
        ok[0] = 0
        go[0] = 0
        wp.atomic_or(loop, LOOP_STOP, STOP_LIST)
        return
    build[0] = 1
    if reorder_every > 0 and need == running and loop[LOOP_BUILDS] % wp.int64(reorder_every) == wp.int64(0):
        reorder[0] = 1
        loop[LOOP_REORDERS] = loop[LOOP_REORDERS] + wp.int64(1)
        dx = wp.max(wp.int64(wp.ceil(extent_x / cell)), wp.int64(1))
        dy = wp.max(wp.int64(wp.ceil(extent_y / cell)), wp.int64(1))
        dz = wp.max(wp.int64(wp.ceil(extent_z / cell)), wp.int64(1))
        while wp.int64(worlds) * dx * dy * dz >= wp.int64(2147483647):
            dx = wp.max(dx // wp.int64(2), wp.int64(1))
            dy = wp.max(dy // wp.int64(2), wp.int64(1))
            dz = wp.max(dz // wp.int64(2), wp.int64(1))
        sort_inv_cell[0] = wp.float32(F1 / cell)
        sort_dims[0] = wp.int32(dx)
        sort_dims[1] = wp.int32(dy)
        sort_dims[2] = wp.int32(dz)


@wp.kernel
def list_built(overflow: wp.array(dtype=wp.int32), rebuild: wp.array(dtype=wp.int32),
               lists: wp.array2d(dtype=wp.float64), reorder: wp.array(dtype=wp.int32), loop: wp.array(dtype=wp.int64),
               ok: wp.array(dtype=wp.int32), go: wp.array(dtype=wp.int32)):
    """After a rebuild, per world: the rebuilt lists are valid and their drift starts at 0, one build more (thread
    0); a list that outgrew its buffer stops the loop before the iteration's springs (the rebuilt lists invalid, the
    slot sort not counted: the host grows the buffer and ends the iteration as it would have from its start; where
    it sorts the slots again, the stable sort of the same keys leaves them where they are)."""
    w = wp.tid()
    if w == 0:
        if overflow[0] != 0:
            ok[0] = 0
            go[0] = 0
            wp.atomic_or(loop, LOOP_STOP, STOP_LIST)
            if reorder[0] != 0:
                loop[LOOP_REORDERS] = loop[LOOP_REORDERS] - wp.int64(1)
        else:
            loop[LOOP_BUILDS] = loop[LOOP_BUILDS] + wp.int64(1)
    if rebuild[w] != 0:
        lists[w, RL_DRIFT] = F0
        lists[w, RL_VALID] = F1
        if overflow[0] != 0:
            lists[w, RL_VALID] = F0


@wp.kernel
def resident_next(stats: wp.array2d(dtype=wp.int32), si: wp.array2d(dtype=wp.int64), kick: wp.array2d(dtype=wp.float64),
                  rc: wp.array2d(dtype=wp.float64), active: wp.array(dtype=wp.int32),
                  mean_valence: wp.array(dtype=wp.float64), lists: wp.array2d(dtype=wp.float64),
                  rebuild: wp.array(dtype=wp.int32), loop: wp.array(dtype=wp.int64), go: wp.array(dtype=wp.int32)):
    """After an iteration and its update, per active world: the next mean valence, the list's measured drift (0 for
    a list rebuilt in it: measured against the old build) and moves, and whether the next iteration may run here
    (the host's quiet test); thread 0 counts the iteration. Any reason to stop clears ``go`` and sets its bit in
    ``loop[LOOP_STOP]``."""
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
    if rebuild[w] != 0:
        lists[w, RL_DRIFT] = F0
    lists[w, RL_S_PREV] = lists[w, RL_S_LAST]
    lists[w, RL_S_LAST] = speed
    if (si[w, SI_EVENTS] & WAKE_EVENTS) != wp.int64(0) or si[w, SI_PHASE] == DONE or (
            si[w, SI_PROBE] != wp.int64(0)) or kick[w, 0] > F0:
        go[0] = 0
        wp.atomic_or(loop, LOOP_STOP, STOP_EVENT)


@wp.kernel
def probe_move(p: wp.array(dtype=wp.vec3), k: wp.array(dtype=wp.int32), flag: wp.array(dtype=wp.int32)):
    """The probe of ``engine.resident.rebuilds_replay``: points move; every other pass rebuilds."""
    i = wp.tid()
    p[i] = p[i] + wp.vec3(0.37, 0.11, 0.0)
    if i == 0:
        k[0] = k[0] + 1
        flag[0] = k[0] % 2


@wp.kernel
def probe_count(keys: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32), cell_start: wp.array(dtype=wp.int32),
                cell_end: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
    """The probe's sums over the rebuilt cell grid: each slot's cell population, weighted by its sorted place."""
    k = wp.tid()
    key = keys[k]
    out[order[k]] = out[order[k]] + (cell_end[key] - cell_start[key]) * (k % 5 + 1)


@wp.kernel
def probe_next(k: wp.array(dtype=wp.int32), go: wp.array(dtype=wp.int32)):
    """The probe's loop ends after six passes."""
    if k[0] >= 6:
        go[0] = 0
