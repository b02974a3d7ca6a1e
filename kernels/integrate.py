"""Temporary positions, the move, damping and velocity kicks."""

import warp as wp

from .reduce import order_bits


@wp.kernel
def predict_positions(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), t: wp.array(dtype=wp.vec3)):
    """Temporary position t = x + v."""
    i = wp.tid()
    t[i] = x[i] + v[i]


@wp.kernel
def predict_positions_with_drift(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    t_build: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    partial: wp.array2d(dtype=wp.int32),
):
    """t = x + v, and partial[i % P, 1] = the largest |t - t_build| (the drift since the candidate list was
    built) of the nodes of that slot, as float32 bits; ``reduce.valence_stats`` folds the P slots (see
    ``move_and_damp``)."""
    i = wp.tid()
    ti = x[i] + v[i]
    t[i] = ti
    bits = order_bits(wp.length(ti - t_build[i]))
    slot = i % partial.shape[0]
    if bits > partial[slot, 1]:
        wp.atomic_max(partial, slot, 1, bits)


@wp.kernel
def move_and_damp(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    damping: float,
    partial: wp.array2d(dtype=wp.int32),
):
    """x += v, the largest |v| into ``partial[i % P, 0]`` (its float32 bits), then v *= damping.

    A float atomic max is a compare-and-swap loop: on one address, the ~10^5 threads a GPU runs at
    once all read the initial 0 and queue up (80 us an iteration on an H100, measured, at any N of
    10^5 and above; 21 us still over 256 slots). The bits of a float >= 0 order as int32 do, so the
    maximum is taken by the int32 atomic max, one instruction with no retry loop, over P slots and
    only where it would raise the value read; ``reduce.valence_stats`` folds the slots into the
    one maximum. Exact: the same float comes out.
    """
    i = wp.tid()
    vi = v[i]
    x[i] = x[i] + vi
    bits = order_bits(wp.length(vi))
    slot = i % partial.shape[0]
    if bits > partial[slot, 0]:
        wp.atomic_max(partial, slot, 0, bits)
    v[i] = vi * damping


@wp.kernel
def gaussian_kick(v: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32), sigma: float, seed: int):
    """Add an isotropic Gaussian velocity of standard deviation ``sigma`` per axis.

    The random stream of a node follows its id (``ids``: the node in each slot), not its slot.
    """
    i = wp.tid()
    state = wp.rand_init(seed, ids[i])
    g = wp.vec3(wp.randn(state), wp.randn(state), wp.randn(state))
    v[i] = v[i] + sigma * g
