"""One finished run as a JSON-ready record, and the worker entry point that makes records from a batch.

A record is the run's report (:func:`warp_lattice.record.report.report_dict`: convergence,
controller rules, parameters, the log of measurements every ``output.every`` iterations, the
basic measurements of each state) plus, per state (``before_compression``,
``after_compression``), the lattice itself (``positions`` (N, 3) scene units, ``edges`` (E, 2))
and its full analysis (:func:`warp_lattice.analysis.summary.analyze_lattice`: geometry, topology,
rigidity, considerations, the dynamic gravity test of Appendix I.10 and the truss solve).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence

from warp_lattice.analysis.summary import analyze_lattice, jsonable
from warp_lattice.engine.result import Result
from warp_lattice.experiment.batch import BatchFn
from warp_lattice.experiment.tasks import SCHEMA, ExperimentConfig, Task
from warp_lattice.lattice import Lattice
from warp_lattice.record.report import report_dict

STATES = ("before_compression", "after_compression")


def run_record(task: Task, result: Result, config: ExperimentConfig, device: str, fingerprint: str) -> dict:
    """The record of ``task`` from its simulation ``result``: report, lattices and their analyses.

    A run stopped by a failed runtime invariant (``result.fault``, e.g. NaN positions) gives only
    ``{"task", "fault", "complete": False}``: the runner reports it and leaves the run pending.
    """
    if result.fault:
        return {"schema": SCHEMA, "complete": False, "task": task.as_dict(), "fault": jsonable(result.fault)}
    scene = task.build_scene()
    t0 = time.perf_counter()
    analyses, errors = {}, {}
    for name, snap in result.states.items():
        try:
            analyses[name] = analyze_lattice(snap.lattice, l0=snap.l0, device=device, seed=task.seed,
                                             truss=config.truss, rigidity=config.rigidity)
        except Exception as exc:  # one lattice the analysis cannot take must not lose the batch's runs
            errors[name] = f"{type(exc).__name__}: {exc}"
    analysis_s = time.perf_counter() - t0
    rec = report_dict(result, scene, analyses)
    if errors:
        rec["analysis_errors"] = errors
    for name, snap in result.states.items():
        rec["states"][name]["lattice"] = lattice_dict(snap.lattice)
    rec.update({"schema": SCHEMA, "complete": True, "fingerprint": fingerprint, "task": task.as_dict(),
                "worker": _worker_name(), "analysis_time_s": analysis_s})
    return jsonable(rec)


def lattice_dict(lattice: Lattice) -> dict:
    """``{"positions": [[x, y, z], ...], "edges": [[i, j], ...]}`` of a lattice (scene units)."""
    return {"positions": lattice.positions.tolist(), "edges": lattice.edges.tolist()}


def lattice_from_record(state: dict, envelope=None) -> Lattice:
    """The :class:`Lattice` stored in a record's state (``record["states"][name]``)."""
    lat = state["lattice"]
    return Lattice(lat["positions"], lat["edges"], envelope)


def execute_batch(tasks: Sequence[Task], config: ExperimentConfig, batch_fn: BatchFn, fingerprint: str) -> list[dict]:
    """Worker side: simulate ``tasks`` with ``batch_fn`` on this worker's device, return their records."""
    from warp_lattice.experiment.cluster import worker_device

    device = worker_device(config.device)
    results = list(batch_fn(list(tasks), device))
    if len(results) != len(tasks):
        raise RuntimeError(f"batch function returned {len(results)} results for {len(tasks)} tasks")
    return [run_record(t, r, config, device, fingerprint) for t, r in zip(tasks, results, strict=True)]


def _worker_name() -> dict:
    try:
        from distributed import get_worker

        name = str(get_worker().name)
    except (ImportError, ValueError):
        name = "local"
    return {"name": name, "host": platform.node()}
