"""The pluggable step "simulate a batch of tasks".

A batch function takes ``(tasks, device)`` and returns one :class:`~warp_lattice.engine.simulate.Result`
per task, in the same order. It runs on a Dask worker, so it must be importable there by name
(a module-level function). Two are built in: ``worlds`` (the default, :func:`simulate_worlds`: the
whole batch as many worlds stepped by the same launches) and ``each`` (:func:`simulate_each`: one
``simulate`` per task, in turn); both give the same lattices. Another drops in with
``--batch-fn package.module:function``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence

from warp_lattice.engine.simulate import Result, simulate
from warp_lattice.errors import ParamError
from warp_lattice.experiment.tasks import Task

BatchFn = Callable[[Sequence[Task], str], Sequence[Result]]
"""``batch_fn(tasks, device) -> [Result, ...]``, one per task, same order."""


def simulate_each(tasks: Sequence[Task], device: str) -> list[Result]:
    """:func:`~warp_lattice.engine.simulate.simulate` once per task, in turn."""
    return [simulate(task.build_scene(), device) for task in tasks]


def simulate_worlds(tasks: Sequence[Task], device: str) -> list[Result]:
    """The default batch function: every task a world of one
    :func:`~warp_lattice.engine.simulate_batch.simulate_batch`; tasks whose parameters a batch cannot share (see
    :func:`~warp_lattice.engine.simulate_batch.batchable`) run one by one."""
    from warp_lattice.engine.simulate_batch import batchable, simulate_batch

    scenes = [task.build_scene() for task in tasks]
    if not batchable(scenes):
        return [simulate(scene, device, handle_signals=False) for scene in scenes]
    return simulate_batch(scenes, device, handle_signals=False)


BUILTIN = {"worlds": simulate_worlds, "each": simulate_each}
"""Batch functions by name (``--batch-fn worlds|each``)."""


def load_batch_fn(spec: str | BatchFn | None) -> BatchFn:
    """A batch function from ``None`` (``worlds``), a built-in name, a callable, or ``"package.module:function"``."""
    if spec is None or spec == "":
        return simulate_worlds
    if callable(spec):
        return spec
    if spec in BUILTIN:
        return BUILTIN[spec]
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


def make_batches(tasks: Sequence[Task], batch_size: int, mix_counts: bool = False) -> list[list[Task]]:
    """Tasks in batches of at most ``batch_size``, largest node count first.

    Without ``mix_counts`` a batch holds one node count (seeds of the same N), largest first: the
    longest-processing-time rule, so the longest runs start early and the workers finish close
    together. With it, the tasks in descending (nodes, seed) order are dealt round-robin into
    ceil(len / batch_size) batches, so every batch holds about the same number of nodes (a batch of
    worlds costs its total node count per iteration, for about as many iterations at any N).
    """
    if batch_size < 1:
        raise ParamError(f"--batch-size must be at least 1 (got {batch_size})")
    if mix_counts:
        ordered = sorted(tasks, key=lambda t: (-t.nodes, t.seed))
        count = -(-len(ordered) // batch_size)
        return [ordered[k::count] for k in range(count)]
    by_nodes: dict[int, list[Task]] = {}
    for t in tasks:
        by_nodes.setdefault(t.nodes, []).append(t)
    out: list[list[Task]] = []
    for n in sorted(by_nodes, reverse=True):
        group = sorted(by_nodes[n], key=lambda t: t.seed)
        out.extend(group[i:i + batch_size] for i in range(0, len(group), batch_size))
    return out
