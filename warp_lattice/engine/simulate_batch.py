"""Many runs in one loop: B scenes as the worlds of the one stepper and the one host loop
(:mod:`warp_lattice.engine.loop`).

Each world keeps its own controller, phase, compression count and iteration limit and stops moving
when it is done, while the others go on. A world's result equals :func:`~warp_lattice.engine.simulate.simulate`
of its scene on the same device (positions, springs, iterations, every logged measurement, the checks), so a
batch is only a faster way to run many scenes.

What a batch does not do that ``simulate`` does: checkpoints and resume (a batch is the unit that is redone),
recorders and the live view. A world that fails a runtime check ends with ``fault`` set (the others go on), and no
exception is raised. One field is the batch's, not the world's: ``spring_buffer_regrowths`` (one shared buffer).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from warp_lattice.engine.loop import LoopOptions, run_loop
from warp_lattice.engine.result import Checks, Result
from warp_lattice.engine.worlds import Worlds, batchable, checked, fill_of  # noqa: F401  (batchable, fill_of: API)
from warp_lattice.errors import ParamError
from warp_lattice.scene.registry import Scene

ResultFn = Callable[[int, Result], None]
"""Called with (world index, its Result) as soon as a world ends (done, its iteration limit, or a fault); its
``wall_time_s`` is then the time since the batch started."""


def simulate_batch(
    scenes: Sequence[Scene],
    device: str = "cpu",
    *,
    on_result: ResultFn | None = None,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 1000,
    check_every: int = 100,
    checks: Checks | None = None,
    handle_signals: bool = True,
    resident: bool = True,
) -> list[Result]:
    """Run every scene to the end of its last compression (or its ``max_iterations``), all in lock-step.

    ``progress(iteration, worlds still running)`` is called every ``progress_every`` iterations and when a world
    ends. ``checks`` (default: finite every ``check_every`` iterations, inside as ``Checks``) are each world's runtime
    checks. In the returned results ``wall_time_s`` is each world's share of the batch's wall time, in proportion
    to its node-iterations (the shares sum to the batch's wall time).
    SIGINT/SIGTERM end the loop after the iteration in progress: unfinished worlds come back with
    ``interrupted`` set and their last sample. ``resident``: run the iterations in which nothing is due resident on
    the device (:mod:`warp_lattice.engine.resident`; the same lattices either way).
    """
    if not scenes:
        raise ParamError("simulate_batch needs at least one scene")
    t0 = time.perf_counter()
    dev, envelopes = checked(scenes, device)
    worlds = Worlds(scenes, dev, envelopes)

    def report(it: int) -> None:
        progress(it, int(worlds.running.sum()))

    run_loop(worlds, LoopOptions(checks=checks or Checks(every=check_every), on_result=on_result,
                                 progress=report if progress is not None else None, progress_every=progress_every,
                                 handle_signals=handle_signals, resident=resident))
    wall = time.perf_counter() - t0
    work = worlds.nodes * worlds.iterations
    for w, r in enumerate(worlds.results):  # shares of the batch's wall time, in proportion to node-iterations
        r.wall_time_s = wall * float(work[w]) / max(float(work.sum()), 1.0)
    return worlds.results
