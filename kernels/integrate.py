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
    motion: wp.array(dtype=wp.float32),
):
    """t = x + v, and motion[1] = the largest |t - t_build| (the drift since the candidate list was built).

    The atomic is issued only where it would raise the value read (see ``move_and_damp``).
    """
    i = wp.tid()
    ti = x[i] + v[i]
    t[i] = ti
    drift = wp.length(ti - t_build[i])
    if drift > motion[1]:
        wp.atomic_max(motion, 1, drift)


@wp.kernel
def move_and_damp(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    damping: float,
    motion: wp.array(dtype=wp.float32),
):
    """x += v, record the largest |v| (atomic max into ``motion[0]``), then v *= damping.

    The atomic is issued only where it would raise the value read, which keeps the atomics on
    that one address few at any N (a stale read only costs an unneeded atomic).
    """
    i = wp.tid()
    vi = v[i]
    x[i] = x[i] + vi
    speed = wp.length(vi)
    if speed > motion[0]:
        wp.atomic_max(motion, 0, speed)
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
