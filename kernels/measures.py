"""A sample's strut measures on the device: the sums that the thesis's per-state measurements (springs, mean length,
its absolute average deviation, valence) are made of, per node, so that a log row costs three node-length copies
instead of the whole lattice (``analysis/basic.py`` measures a lattice on the host; these are its numbers).

A spring is node i's where i < j (:func:`springs.candidate_spring`, the test the spring buffer is written with), so
each is counted once; its length is measured at the positions x after the move, in float64, as a lattice's are, and
summed in fixed point: ``LENGTH_UNITS`` to the world's threshold D of the iteration, rounded, in int64 (a length
differs from its float64 value by at most 2.4e-10 D). Integer sums are exact in any order, so a lattice has the same
sums whatever its slots' order, alone or in a batch, on any device; they stay below 2^63 for up to 2 x 10^9 springs
of 2 D (a spring is at most D long at the temporary positions it was made at).
"""

import warp as wp

from .rows import WF_THRESHOLD, world_of
from .springs import candidate_spring

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

LENGTH_UNITS = 2.0**31
"""Fixed-point units of a length in one threshold D."""


@wp.func
def fixed(length: wp.float64, units: wp.float64):
    """A length in int64 fixed point, ``units`` to a length unit, rounded to the nearest."""
    return wp.int64(wp.floor(length * units + wp.float64(0.5)))


@wp.func
def strut_length(x: wp.array(dtype=wp.vec3), i: int, j: int):
    """|x[j] - x[i]| in float64."""
    a = x[i]
    b = x[j]
    dx = wp.float64(b[0]) - wp.float64(a[0])
    dy = wp.float64(b[1]) - wp.float64(a[1])
    dz = wp.float64(b[2]) - wp.float64(a[2])
    return wp.sqrt(dx * dx + dy * dy + dz * dz)


@wp.kernel
def strut_sums(
    x: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    candidates: wp.array2d(dtype=wp.int32),
    candidate_count: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    asked: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    use_cut: int,
    cut: wp.array2d(dtype=wp.int8),
    mean: wp.array(dtype=wp.float64),
    deviations: int,
    sums: wp.array(dtype=wp.int64),
    valence: wp.array(dtype=wp.int32),
):
    """Per slot of an ``asked`` world, over its springs (:func:`fixed`): the sum of their lengths into ``sums``, each
    adding one to the ``valence`` of both its nodes (zeroed before); or, with ``deviations`` = 1, the sum of
    |length - mean[w]| (the valences untouched)."""
    i = wp.tid()
    w = world_of(start, i)
    if asked[w] == 0:
        return
    p = t[i]
    r = wf[w, WF_THRESHOLD]
    q = wp.float64(LENGTH_UNITS) / wp.float64(r)
    m = mean[w]
    total = wp.int64(0)
    for c in range(candidate_count[i]):
        j = candidate_spring(t, candidates, c, i, p, r * r, use_cut, cut)
        if j >= 0:
            length = strut_length(x, i, j)
            if deviations == 0:
                total += fixed(length, q)
                wp.atomic_add(valence, i, 1)
                wp.atomic_add(valence, j, 1)
            else:
                total += fixed(wp.abs(length - m), q)
    sums[i] = total
