"""Reductions the controller reads every iteration."""

import warp as wp


@wp.kernel
def valence_range(valence: wp.array(dtype=wp.int32), stats: wp.array(dtype=wp.int32)):
    """stats[1] = min valence, stats[2] = max valence (atomics; host seeds them)."""
    i = wp.tid()
    k = valence[i]
    wp.atomic_min(stats, 1, k)
    wp.atomic_max(stats, 2, k)
