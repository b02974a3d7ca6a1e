"""Reductions the controller reads every iteration."""

import warp as wp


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


@wp.kernel
def valence_stats(
    valence: wp.array(dtype=wp.int32),
    n: int,
    stride: int,
    band_min: int,
    band_max: int,
    stats: wp.array(dtype=wp.int32),
    partial: wp.array2d(dtype=wp.int32),
):
    """stats[1] = min valence, stats[2] = max valence, stats[3] = sum of valences (= 2 springs),
    stats[4] = nodes below ``band_min``, stats[5] = nodes above ``band_max``.

    Grid-stride (``stride`` = the launch size): each thread folds every stride-th node, then adds its
    partial result with one atomic each, and min/max only where they would change the value, so
    the atomics on these three addresses stay few at any N. The host seeds stats[1..3].

    Thread b < P also folds slot b of the move's partial maxima (largest |v|, largest drift; float32
    bits, the int32 maximum of which is the float maximum) into stats[6] and stats[7] and clears the
    slot for the next iteration (launch size >= P).
    """
    b = wp.tid()
    s = int(0)
    lo = int(2147483647)
    hi = int(0)
    below = int(0)
    above = int(0)
    i = b
    while i < n:
        s, lo, hi, below, above = fold_valence(valence[i], band_min, band_max, s, lo, hi, below, above)
        i += stride
    wp.atomic_add(stats, 3, s)
    if below > 0:
        wp.atomic_add(stats, 4, below)
    if above > 0:
        wp.atomic_add(stats, 5, above)
    if lo < stats[1]:
        wp.atomic_min(stats, 1, lo)
    if hi > stats[2]:
        wp.atomic_max(stats, 2, hi)
    if b < partial.shape[0]:
        speed = partial[b, 0]
        drift = partial[b, 1]
        partial[b, 0] = 0
        partial[b, 1] = 0
        if speed > stats[6]:
            wp.atomic_max(stats, 6, speed)
        if drift > stats[7]:
            wp.atomic_max(stats, 7, drift)
