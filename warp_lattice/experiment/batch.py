"""The pluggable step "simulate a batch of tasks": one ``simulate`` per task today.

A batch function takes ``(tasks, device)`` and returns one :class:`~warp_lattice.simulate.Result`
per task, in the same order. It runs on a Dask worker, so it must be importable there by name
(a module-level function). A batched implementation ("many worlds in one launch") drops in
unchanged: ``run_experiment(..., batch_fn=my_batched_simulate, batch_size=5)`` or on the
command line ``--batch-fn package.module:function --batch-size 5``. Batches are formed from
tasks of one node count (seeds of the same N), so worlds of a batch have equal sizes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence

from ..errors import ParamError
from ..simulate import Result, simulate
from .tasks import Task

BatchFn = Callable[[Sequence[Task], str], Sequence[Result]]
"""``batch_fn(tasks, device) -> [Result, ...]``, one per task, same order."""


def simulate_each(tasks: Sequence[Task], device: str) -> list[Result]:
    """The default batch function: :func:`~warp_lattice.simulate.simulate` once per task, in turn."""
    return [simulate(task.build_scene(), device) for task in tasks]


def load_batch_fn(spec: str | BatchFn | None) -> BatchFn:
    """A batch function from ``None`` (the default), a callable, or ``"package.module:function"``."""
    if spec is None or spec == "":
        return simulate_each
    if callable(spec):
        return spec
    module, _, name = str(spec).partition(":")
    if not module or not name:
        raise ParamError(f"--batch-fn {spec!r}: write package.module:function")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ParamError(f"--batch-fn {spec!r} cannot be loaded: {exc}") from None
    if not callable(fn):
        raise ParamError(f"--batch-fn {spec!r} is not callable")
    return fn


def make_batches(tasks: Sequence[Task], batch_size: int) -> list[list[Task]]:
    """Tasks grouped by node count, in chunks of at most ``batch_size``; largest node count first.

    Largest first is the longest-processing-time rule: the longest runs start early, so the
    workers finish close together.
    """
    if batch_size < 1:
        raise ParamError(f"--batch-size must be at least 1 (got {batch_size})")
    by_nodes: dict[int, list[Task]] = {}
    for t in tasks:
        by_nodes.setdefault(t.nodes, []).append(t)
    out: list[list[Task]] = []
    for n in sorted(by_nodes, reverse=True):
        group = sorted(by_nodes[n], key=lambda t: t.seed)
        out.extend(group[i:i + batch_size] for i in range(0, len(group), batch_size))
    return out
