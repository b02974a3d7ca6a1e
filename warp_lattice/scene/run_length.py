"""How long a complete run is expected to take, and the guard that ends one that does not finish.

The run's length is estimated from the pad's travel (``count`` compressions, down and up, ``pad_step`` an iteration),
times :func:`run_length_factor`. At the thesis pace complete runs took 1.2 times the travel at 100 nodes (35,964
iterations), 2.3 at 1,000 (70,197), 2.5-2.9 at 8,000 (149,572-175,946, seeds 2 and 1) and about 2.3 at 10^6 (about
700,000, from a run stopped at 400,000): the plan takes 1.4, which fits the small runs of the population. The spacing
pace's pad is 10 times faster above 1,000 nodes, its waits for equilibrium are not (cube, seed 1, iterations against
the travel): with the thesis's still test 100 nodes 9,358-11,146 against 1,392 (6.7-8.0 times), 1,000 nodes 34,222
against 3,000 (11.4), 3,000 nodes 73,934 against 4,327 (17.1), 8,000 nodes 108,243 against 6,000 (18.0), 100,000 nodes
285,208 against 13,925 (20.5, on an H200): the plan takes 8 (N / 100)^0.15; with ``still_fraction`` 0.1, 1,000 nodes
23,714 (7.9), 3,000 nodes 40,359 (9.3), 8,000 nodes 46,494 (7.7): the plan takes 8.5 (measured at 1,000-8,000 nodes
only; the thesis pace with the still test is taken as the thesis pace, unmeasured).

The guard (``simulation.max_iterations = 0``, the default) is :data:`GUARD_FACTOR` times that, at least
:data:`GUARD_MIN`: at 10^6 nodes the thesis pace needs more than 400,000 iterations (bench/NOTES.md), so a fixed
guard there ended every default run unconverged. Four times the plan is 5.6 times the travel at the thesis pace,
1.9 times the longest run measured; a run that loops for ever still ends.
"""

from __future__ import annotations

RUN_LENGTH_FACTOR = {"thesis": 1.4, "spacing": 8.0, "spacing_still": 8.5, "spacing_between": 7.0}
"""Expected iterations of a complete run, as a multiple of the pad's travel: the thesis pace; the spacing pace at 100
nodes (growing as (N / 100)^SPACING_GROWTH above); the spacing pace with the still test (``still_fraction`` > 0); and
with the holds' own still test as well (``still_fraction_between`` > 0, as in ``--preset fast``) at 100 nodes,
shrinking as (N / 100)^BETWEEN_GROWTH above (measured 6.85 at 100 nodes, 5.64 at 1,000, 4.06-4.53 at 8,000, 2.99 at
10^6)."""
SPACING_GROWTH = 0.15
BETWEEN_GROWTH = -0.09
GUARD_FACTOR = 4
"""The automatic guard is this many times the expected length..."""
GUARD_MIN = 400_000
"""...and at least this many iterations (the fixed guard it replaces)."""


def pad_travel_iterations(scene) -> int:
    """Iterations the pad needs to travel: ``count`` compressions, each down to ``depth`` of the height and back
    up, ``pad_step`` an iteration (the floor of a complete run's length)."""
    from warp_lattice.scene.scale import run_scale

    p = scene.params
    env = scene.envelope
    lo, hi = env.bounds
    height = float(hi[2] - lo[2])
    scale = run_scale(p, env.volume)
    travel = (1.0 - p.compression.depth) * height
    return round(p.compression.count * 2 * travel / scale.pad_step) if scale.pad_step > 0 else 0


def run_length_factor(scene) -> float:
    """How many times the pad's travel a complete run of ``scene`` is expected to take (:data:`RUN_LENGTH_FACTOR`)."""
    c = scene.params.controller
    if c.pace == "thesis":
        return RUN_LENGTH_FACTOR["thesis"]
    if c.still_fraction > 0 and c.still_fraction_between > 0:
        grow = max(1.0, scene.params.simulation.nodes / 100) ** BETWEEN_GROWTH
        return RUN_LENGTH_FACTOR["spacing_between"] * grow
    if c.still_fraction > 0:
        return RUN_LENGTH_FACTOR["spacing_still"]
    return RUN_LENGTH_FACTOR["spacing"] * max(1.0, scene.params.simulation.nodes / 100) ** SPACING_GROWTH


def expected_iterations(scene, capped: bool = True) -> int:
    """The iterations a complete run of ``scene`` is expected to take (``capped``: at most its
    :func:`iteration_limit`, which only a given ``max_iterations`` can be: the automatic one is larger)."""
    travel = pad_travel_iterations(scene)
    expected = int(run_length_factor(scene) * travel) if travel else 10_000  # no compression: growth and rest only
    given = scene.params.simulation.max_iterations
    return max(1, min(expected, given) if capped and given > 0 else expected)


def iteration_limit(scene) -> int:
    """The guard of a run of ``scene``: ``simulation.max_iterations``, or where it is 0 (the default)
    :data:`GUARD_FACTOR` times the expected length, at least :data:`GUARD_MIN` iterations."""
    given = scene.params.simulation.max_iterations
    return given if given > 0 else max(GUARD_MIN, GUARD_FACTOR * expected_iterations(scene, capped=False))
