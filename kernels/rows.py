"""The layout of the per-world rows every iteration kernel reads: 1..B independent lattices ("worlds") in one launch.

Every node slot belongs to one world: the slots of world w are the contiguous range ``start[w] .. start[w + 1]``
(``start``: (B + 1,) int32), found from the slot by :func:`world_of` (no per-node array is read: for one world the
lookup reads nothing). A run alone is a batch of one world. Per-world numbers live in small arrays indexed by
the world: ``wf`` (B, WF_COLUMNS) float32 with l0, the threshold D, k, k_a, the pad height, the damping, the strut
test's tolerances and the inset of the iteration; ``active`` (B,) int32 (0: the world is finished and its nodes stay
put); the reductions go to ``stats`` (B, WS_COLUMNS) int32. Worlds never
interact: the cell grid's cells are per world and every query names its world. With the
fixed-point force sums a world's lattice is bit-identical to the same lattice run alone.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

WF_L0 = wp.constant(0)
WF_THRESHOLD = wp.constant(1)
WF_K = wp.constant(2)
WF_KA = wp.constant(3)
WF_PAD = wp.constant(4)
WF_DAMPING = wp.constant(5)
WF_STRUT = wp.constant(6)
"""The strut test's tolerance, scene units (< 0: a convex envelope, no test; see ``struts.strut_inside``)."""
WF_INSET = wp.constant(7)
"""How far the envelope is contracted (compression mode "contract"; 0: the pad's response)."""
WF_LOOK_AHEAD = wp.constant(8)
"""The springs' positions are t = x + WF_LOOK_AHEAD v: 1, the temporary positions (the thesis's); 0, the current."""
WF_STRUT_FADE = wp.constant(9)
"""How far outside a strut has lost all its pull, scene units (``simulation.strut_fade`` times ``WF_STRUT``, where
it begins to lose it; see ``struts.flag_pairs``)."""
WF_COLUMNS = 10

CUT_NONE = wp.constant(wp.int8(0))
"""A candidate pair's ``cut`` (LatticeState.cut), the part of its spring's pull taken away, in CUT_ALL-ths: none,
a whole spring (its segment inside up to the tolerance)."""
CUT_ALL = wp.constant(wp.int8(100))
"""All of it: no spring, the repulsion alone (its segment passes WF_STRUT_FADE or more outside)."""

WS_MIN = wp.constant(0)
WS_MAX = wp.constant(1)
WS_DEGREE_SUM = wp.constant(2)
WS_BELOW = wp.constant(3)
WS_ABOVE = wp.constant(4)
WS_SPEED = wp.constant(5)
"""The largest |v| of the move, as its float32 bits (``reduce.order_bits``: they order as int32 do)."""
WS_DRIFT = wp.constant(6)
"""The largest drift |t - t_build| of a temporary position since the candidate list was built, float32 bits."""
WS_MOVING = wp.constant(7)
"""Nodes whose move was at least the world's rest speed (``controller.still_fraction``'s count; 0 where not counted)."""
WS_COLUMNS = 8
"""Columns of a world's row of statistics, int32: min and max valence, the valence sum (2 springs), nodes below and
above the band, the largest speed and drift, the nodes moving at the rest speed or faster. The kernels spread them
over partial rows first (``partial``: (B x slots, WS_COLUMNS), slot ``w * slots + i % slots``), so no one address
takes every thread's atomics, and ``reduce.fold`` folds the slots into the world's row."""


@wp.func
def world_of(start: wp.array(dtype=wp.int32), i: int):
    """The world of slot ``i``: the w with start[w] <= i < start[w + 1] (a binary search over the B + 1 offsets, which
    stay in the cache; none for one world)."""
    lo = int(0)
    hi = start.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if start[mid] <= i:
            lo = mid
        else:
            hi = mid
    return lo
