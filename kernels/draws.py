"""The counter-based draws on the device: draw ``counter`` of stream ``key``, SplitMix64, the same numbers as
:func:`warp_lattice.engine.draws.uniform` on the host (integer arithmetic and one exact scaling by 2^-53)."""

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code

GOLDEN = wp.constant(wp.uint64(0x9E3779B97F4A7C15))
MIX1 = wp.constant(wp.uint64(0xBF58476D1CE4E5B9))
MIX2 = wp.constant(wp.uint64(0x94D049BB133111EB))
UNIT = wp.constant(wp.float64(2.0**-53))


@wp.func
def draw(key: wp.uint64, counter: wp.int64):
    """Draw ``counter`` of stream ``key`` in [0, 1) (:func:`warp_lattice.engine.draws.uniform`)."""
    z = key + wp.uint64(counter + wp.int64(1)) * GOLDEN
    z = (z ^ (z >> wp.uint64(30))) * MIX1
    z = (z ^ (z >> wp.uint64(27))) * MIX2
    z = z ^ (z >> wp.uint64(31))
    return wp.float64(z >> wp.uint64(11)) * UNIT
