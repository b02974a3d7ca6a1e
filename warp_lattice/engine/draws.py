"""The controller's random draws: counter-based, so that a draw is a function of (key, counter) alone.

A draw is SplitMix64's finaliser of ``key + (counter + 1) * golden`` (64-bit wrap-around), its top 53 bits as a
double in [0, 1). Nothing is carried between draws but the counter, so the same numbers come out of this module
(Python integers) and of a Warp kernel (``kernels/control.py``, uint64 arithmetic), on any device, for any number of
worlds, in any order of evaluation; a checkpoint holds one integer per world.

Each run's key is :func:`stream_key` of its seed (``simulation.seed``); its counter starts at 0 and each draw
advances it by one: the jam breaker takes two (its size, its sign), a jam kick one (the seed of its Gaussian).
"""

from __future__ import annotations

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
"""2^64 / the golden ratio: SplitMix64's increment."""
MIX1 = 0xBF58476D1CE4E5B9
MIX2 = 0x94D049BB133111EB
CONTROLLER_STREAM = 0x636F6E74726F6C31
"""Added to the seed's mix, so the controller's stream is not the one of another use of the same seed."""
UNIT = 2.0**-53
KICK_SEEDS = 2**31 - 2
"""A kick's seed is 1 + floor(u * KICK_SEEDS): in [1, 2^31 - 2], a positive int32 for ``wp.rand_init``."""


def mix(z: int) -> int:
    """SplitMix64's finaliser of the 64-bit integer ``z``."""
    z = ((z ^ (z >> 30)) * MIX1) & MASK
    z = ((z ^ (z >> 27)) * MIX2) & MASK
    return z ^ (z >> 31)


def stream_key(seed: int) -> int:
    """The key of the controller's draws for a run of seed ``seed``."""
    return mix(((int(seed) & MASK) * GOLDEN + CONTROLLER_STREAM) & MASK)


def uniform(key: int, counter: int) -> float:
    """Draw ``counter`` of stream ``key``: a double in [0, 1) (a multiple of 2^-53)."""
    return (mix((key + (counter + 1) * GOLDEN) & MASK) >> 11) * UNIT


def kick_seed(u: float) -> int:
    """The seed of a jam kick's Gaussian from the draw ``u``."""
    return 1 + int(u * KICK_SEEDS)
