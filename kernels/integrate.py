"""Temporary positions, the move, damping and velocity kicks."""

import warp as wp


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
    partial: wp.array2d(dtype=wp.float32),
):
    """t = x + v, and partial[i % P, 1] = the largest |t - t_build| (the drift since the candidate list was
    built) of the nodes of that slot; ``reduce.valence_stats`` folds the P slots (see ``move_and_damp``)."""
    i = wp.tid()
    ti = x[i] + v[i]
    t[i] = ti
    drift = wp.length(ti - t_build[i])
    slot = i % partial.shape[0]
    if drift > partial[slot, 1]:
        wp.atomic_max(partial, slot, 1, drift)


@wp.kernel
def move_and_damp(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    damping: float,
    partial: wp.array2d(dtype=wp.float32),
):
    """x += v, the largest |v| into ``partial[i % P, 0]``, then v *= damping.

    A float atomic max is a compare-and-swap loop: on one address, the ~10^5 threads a GPU runs at
    once all read the initial 0 and queue up (80 us an iteration on an H100, measured, at any N of
    10^5 and above). Spread over P slots, and issued only where it would raise the value read, they
    stay few per address; ``reduce.valence_stats`` folds the slots into the one maximum.
    """
    i = wp.tid()
    vi = v[i]
    x[i] = x[i] + vi
    speed = wp.length(vi)
    slot = i % partial.shape[0]
    if speed > partial[slot, 0]:
        wp.atomic_max(partial, slot, 0, speed)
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
