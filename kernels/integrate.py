"""Temporary positions, the move, damping and velocity kicks."""

import warp as wp

from .reduce import order_bits
from .rows import WF_DAMPING, WF_LOOK_AHEAD, WS_DRIFT, WS_MOVING, WS_SPEED, world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.kernel
def predict(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    t_build: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    slots: int,
    partial: wp.array2d(dtype=wp.int32),
):
    """The springs' positions t = x + a v (a = ``WF_LOOK_AHEAD``: 1, the temporary positions; 0, the current ones:
    both exact, as v * 1 = v and v * 0 = 0) for the nodes of active worlds; the largest |t - t_build| of world w's nodes
    into its partial rows ``partial[w * slots + i % slots, WS_DRIFT]`` as float32 bits (folded by ``reduce.fold``)."""
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    ti = x[i] + v[i] * wf[w, WF_LOOK_AHEAD]
    t[i] = ti
    d = order_bits(wp.length(ti - t_build[i]))
    k = w * slots + i % slots
    if d > partial[k, WS_DRIFT]:
        wp.atomic_max(partial, k, WS_DRIFT, d)


@wp.kernel
def move_and_damp(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    wf: wp.array2d(dtype=wp.float32),
    rest: wp.array(dtype=wp.float32),
    slots: int,
    partial: wp.array2d(dtype=wp.int32),
):
    """x += v, the largest |v| of world w's move into its partial rows (as ``predict``), v *= the world's damping.
    Where ``rest[w]`` > 0, the nodes whose |v| is at least ``rest[w]`` (or NaN) are counted too (``WS_MOVING``: the
    controller's still test of ``controller.still_fraction``); an integer sum, so the count is exact in any order.

    A float atomic max is a compare-and-swap loop: on one address, the ~10^5 threads a GPU runs at once all read the
    initial 0 and queue up (80 us an iteration on an H100, measured, at any N of 10^5 and above). The bits of a float
    >= 0 order as int32 do, so the maximum is taken by the int32 atomic max, one instruction with no retry loop, over
    the partial rows and only where it would raise the value read; ``reduce.fold`` folds them. Exact: the same float
    comes out."""
    i = wp.tid()
    w = world_of(start, i)
    if active[w] == 0:
        return
    vi = v[i]
    x[i] = x[i] + vi
    speed = wp.length(vi)
    s = order_bits(speed)
    k = w * slots + i % slots
    if s > partial[k, WS_SPEED]:
        wp.atomic_max(partial, k, WS_SPEED, s)
    r = rest[w]
    if r > 0.0 and (speed >= r or wp.isnan(speed)):
        wp.atomic_add(partial, k, WS_MOVING, 1)
    v[i] = vi * wf[w, WF_DAMPING]


@wp.kernel
def gaussian_kick(
    v: wp.array(dtype=wp.vec3),
    ids: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    seed: wp.array(dtype=wp.int32),
):
    """Add an isotropic Gaussian velocity of std ``sigma[w]`` per axis to the nodes of world w (0: none); a node's
    random stream follows its id within its world (``ids``: the node in each slot), not its slot."""
    i = wp.tid()
    w = world_of(start, i)
    s = sigma[w]
    if s > 0.0:
        state = wp.rand_init(seed[w], ids[i] - start[w])
        g = wp.vec3(wp.randn(state), wp.randn(state), wp.randn(state))
        v[i] = v[i] + s * g
