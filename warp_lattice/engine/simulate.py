"""A run alone: :func:`simulate` (a batch of one world of the one host loop, :mod:`warp_lattice.engine.loop`), with
recorders, checkpoints, resume and a live view.

Reliability (see README "Troubleshooting"): inputs are checked before any kernel runs
(:func:`~warp_lattice.scene.validate.preflight`); runtime invariants every ``checks.every`` iterations
(:mod:`warp_lattice.engine.invariants`); SIGINT/SIGTERM finish the iteration and stop cleanly
(:mod:`warp_lattice.engine.interrupts`); checkpoints hold the full state and resume bit-identically on
the CPU (:mod:`warp_lattice.engine.checkpoint`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from warp_lattice.engine import checkpoint as ck
from warp_lattice.engine.loop import LoopOptions, brace_final, run_loop
from warp_lattice.engine.result import (  # noqa: F401  (the run's types, imported from here by the stages after)
    DEFAULT_CHECKS,
    CheckpointPolicy,
    Checks,
    ProgressFn,
    Recorder,
    Result,
    Snapshot,
)
from warp_lattice.engine.resume_checks import check_resumable
from warp_lattice.engine.worlds import Worlds, checked
from warp_lattice.errors import InvariantError
from warp_lattice.scene.registry import Scene

__all__ = ["CheckpointPolicy", "Checks", "ProgressFn", "Recorder", "Result", "Snapshot", "brace_final", "simulate"]


def simulate(
    scene: Scene,
    device: str = "cpu",
    recorders: Sequence[Recorder] = (),
    progress: ProgressFn | None = None,
    progress_every: int = 200,
    *,
    checks: Checks = DEFAULT_CHECKS,
    checkpoint: CheckpointPolicy | None = None,
    resume: ck.Checkpoint | str | Path | None = None,
    handle_signals: bool = True,
    graph: bool | None = None,
    watch=None,
    resident: bool = True,
) -> Result:
    """Run a scene to the end of its last compression (or ``max_iterations``).

    Inputs are validated first (one :class:`~warp_lattice.errors.LatticeError` per problem).
    SIGINT/SIGTERM (with ``handle_signals``, in the main thread) or Ctrl-C end the loop cleanly:
    the result says ``interrupted``, recorders still finish their files, and with a
    ``checkpoint`` policy the state is saved. ``resume`` (a checkpoint or its path) continues
    that run instead of sampling initial positions: the same scene and parameters (only
    ``simulation.max_iterations`` and ``output.every`` may change); on the CPU the result is
    bit-identical to an uninterrupted run. Recorders of a resumed run see the samples from the
    resume point on (the log and the states reached before are carried over in the result).

    ``graph``: replay each iteration from captured graphs (None, the default: yes) or launch its kernels one by one
    (False); the same lattice bit for bit. ``resident`` (with graphs, without ``watch``): run the iterations in which
    nothing is due as loops resident on the device (:mod:`warp_lattice.engine.resident`); the same lattice bit for
    bit.

    ``watch`` (a :class:`~warp_lattice.view.feed.LiveFeed`): asked between iterations whether it wants the lattice
    (``due()``), then handed it (``tick(...)``), which may hold the loop while a viewer pauses the run; it never
    changes the lattice.

    Raises :class:`~warp_lattice.errors.InvariantError` (after the recorders have finished, with
    the result attached) when a runtime invariant fails.
    """
    dev, (envelope,) = checked([scene], device)
    saved = _load_resume(resume, scene)
    worlds = Worlds([scene], dev, [envelope], saved=saved, graph=graph)
    result = worlds.results[0]
    result.run_id = (saved.run_id if saved is not None else "") or ck.new_run_id()

    def report(it: int) -> None:
        worlds.control.sync_to()
        progress(it, worlds.controllers[0], worlds.stats_of(0))

    run_loop(worlds, LoopOptions(recorders=[tuple(recorders)], checks=checks, checkpoint=checkpoint,
                                 progress=report if progress is not None else None, progress_every=progress_every,
                                 watch=watch, handle_signals=handle_signals, resident=resident,
                                 wall_offset=saved.wall_time_s if saved else 0.0))
    if result.fault:
        raise InvariantError(result.fault["message"], result, result.fault)
    return result


def _load_resume(resume, scene: Scene) -> ck.Checkpoint | None:
    if resume is None:
        return None
    saved = resume if isinstance(resume, ck.Checkpoint) else ck.read_checkpoint(resume)
    check_resumable(saved, scene, "" if isinstance(resume, ck.Checkpoint) else resume)
    return saved
