"""Reductions the controller reads every iteration."""

import warp as wp

from .rows import WS_ABOVE, WS_BELOW, WS_DEGREE_SUM, WS_DRIFT, WS_MAX, WS_MIN, WS_MOVING, WS_SPEED, world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.func
def order_bits(x: float):
    """The int32 bits of ``x`` >= 0, which order as the floats do, so an int32 atomic max takes the float maximum
    (one instruction, no compare-and-swap loop). NaN counts as +inf: a NaN speed is never read as rest."""
    if wp.isnan(x):
        return wp.cast(wp.inf, wp.int32)
    return wp.cast(x, wp.int32)


@wp.func
def fold_valence(k: int, band_min: int, band_max: int, s: int, lo: int, hi: int, below: int, above: int):
    """One node's valence ``k`` folded into a thread's (sum, min, max, below the band, above the band)."""
    if k < band_min:
        below += 1
    if k > band_max:
        above += 1
    return s + k, wp.min(lo, k), wp.max(hi, k), below, above


@wp.func
def flush_valence(partial: wp.array2d(dtype=wp.int32), k: int, s: int, lo: int, hi: int, below: int, above: int):
    """A thread's folded valences of one world into its partial row ``k``."""
    wp.atomic_add(partial, k, WS_DEGREE_SUM, s)
    if below > 0:
        wp.atomic_add(partial, k, WS_BELOW, below)
    if above > 0:
        wp.atomic_add(partial, k, WS_ABOVE, above)
    if lo < partial[k, WS_MIN]:
        wp.atomic_min(partial, k, WS_MIN, lo)
    if hi > partial[k, WS_MAX]:
        wp.atomic_max(partial, k, WS_MAX, hi)
    return 0


@wp.kernel
def valence_stats(
    valence: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    band: wp.array2d(dtype=wp.int32),
    n: int,
    stride: int,
    slots: int,
    partial: wp.array2d(dtype=wp.int32),
):
    """Per world: min and max valence, valence sum (2 springs), nodes below / above its band (``band[w]`` = min,
    max), into the world's partial rows (``reduce.fold`` folds them into its row of statistics).

    Grid-stride (``stride`` = the launch size): thread b folds every stride-th node of a world in a tight loop, then
    adds its partial result to row ``w * slots + b % slots`` with one atomic each (min and max only where they
    would change it), so no address takes more than stride / slots threads' atomics; a thread whose nodes span
    several worlds flushes at each world's end.
    """
    b = wp.tid()
    i = b
    while i < n:
        w = world_of(start, i)
        end = wp.min(start[w + 1], n)
        band_min = band[w, 0]
        band_max = band[w, 1]
        s = int(0)
        lo = int(2147483647)
        hi = int(0)
        below = int(0)
        above = int(0)
        while i < end:
            s, lo, hi, below, above = fold_valence(valence[i], band_min, band_max, s, lo, hi, below, above)
            i += stride
        flush_valence(partial, w * slots + b % slots, s, lo, hi, below, above)


@wp.kernel
def fold(slots: int, partial: wp.array2d(dtype=wp.int32), stats: wp.array2d(dtype=wp.int32)):
    """stats[w] = world w's partial rows folded (sums added, minima and maxima taken; the speed and drift maxima
    compare as int32 bits), and the rows reset for the next iteration (min to int32 max, the rest 0). One thread a
    row; the host seeds ``stats`` (min: int32 max, the rest 0)."""
    k = wp.tid()
    w = k // slots
    s = partial[k, WS_DEGREE_SUM]
    lo = partial[k, WS_MIN]
    hi = partial[k, WS_MAX]
    below = partial[k, WS_BELOW]
    above = partial[k, WS_ABOVE]
    speed = partial[k, WS_SPEED]
    drift = partial[k, WS_DRIFT]
    moving = partial[k, WS_MOVING]
    partial[k, WS_DEGREE_SUM] = 0
    partial[k, WS_MIN] = 2147483647
    partial[k, WS_MAX] = 0
    partial[k, WS_BELOW] = 0
    partial[k, WS_ABOVE] = 0
    partial[k, WS_SPEED] = 0
    partial[k, WS_DRIFT] = 0
    partial[k, WS_MOVING] = 0
    if s != 0:
        wp.atomic_add(stats, w, WS_DEGREE_SUM, s)
    if below > 0:
        wp.atomic_add(stats, w, WS_BELOW, below)
    if above > 0:
        wp.atomic_add(stats, w, WS_ABOVE, above)
    if moving > 0:
        wp.atomic_add(stats, w, WS_MOVING, moving)
    if lo < stats[w, WS_MIN]:
        wp.atomic_min(stats, w, WS_MIN, lo)
    if hi > stats[w, WS_MAX]:
        wp.atomic_max(stats, w, WS_MAX, hi)
    if speed > stats[w, WS_SPEED]:
        wp.atomic_max(stats, w, WS_SPEED, speed)
    if drift > stats[w, WS_DRIFT]:
        wp.atomic_max(stats, w, WS_DRIFT, drift)
