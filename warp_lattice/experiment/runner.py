"""Run the experiment: pending tasks -> batches -> Dask -> the store, then the outputs.

The client submits one Dask task per batch (:func:`.batch.make_batches`); each worker
simulates its batch with the batch function and analyses the states; each batch's records
come back to this process, which writes them into ``results/runs/`` as they arrive, so the
store is on the machine that runs the command whichever worker ran the task. A failed batch
is reported and left pending (a later ``--resume`` retries it); nothing finished is redone.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from warp_lattice.experiment.batch import BatchFn, load_batch_fn, make_batches, simulate_worlds
from warp_lattice.experiment.cluster import close_local, local_devices, open_client
from warp_lattice.experiment.record import execute_batch
from warp_lattice.experiment.store import ResultsStore
from warp_lattice.experiment.tasks import ExperimentConfig


@dataclass
class ExperimentRun:
    """What :func:`run_experiment` did."""

    out: Path
    fingerprint: str
    total: int = 0
    """Runs in the configuration."""
    skipped: int = 0
    """Already in the store (resumed)."""
    ran: int = 0
    failed: list[str] = field(default_factory=list)
    """One line per failed batch: its tasks and the error."""
    not_converged: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    outputs: list[Path] = field(default_factory=list)


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    *,
    resume: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    batch_fn: BatchFn | str | None = None,
    batch_size: int = 0,
    outputs: bool = True,
    ablations: Path | None = None,
    progress: Callable[[str], None] | None = print,
    client=None,
) -> ExperimentRun:
    """Run every pending (nodes, seed) task of ``config`` into the store at ``out``, then write the outputs.

    Args:
        config: the population and its parameters.
        out: the results folder (created).
        resume: continue an experiment already in ``out`` (skip its finished runs).
        scheduler: address of a running Dask scheduler; None starts a local cluster
            (:func:`.cluster.start_local_cluster`: one worker per device).
        workers: local workers on ``cpu`` (default 1), or at most this many GPUs for ``cuda``.
        processes: local workers as processes (False: threads of this process; for tests).
        batch_fn: the batch function, ``"worlds"`` (default: a batch is many worlds of one loop), ``"each"``
            (one ``simulate`` per task) or ``"module:function"``.
        batch_size: tasks per batch; 0 (default): for ``worlds`` one batch per GPU worker, about ten per CPU worker
            (at most :data:`MAX_AUTO_BATCH`; its batches mix node counts), else 1 (batches of one node count).
        outputs: aggregate, draw and report afterwards (:func:`.outputs.write_outputs`).
        ablations: a folder of ablation folders for the report's section (:mod:`.ablations`).
        progress: called with one line per finished run or failed batch (None: silent).
        client: an existing ``distributed.Client`` to use (not closed here).
    """
    t0 = time.perf_counter()
    say = progress or (lambda _line: None)
    fn = load_batch_fn(batch_fn)
    store = ResultsStore(out)
    fingerprint = store.open(config, resume)
    tasks = config.tasks()
    pending = store.pending(tasks, fingerprint)
    run = ExperimentRun(Path(out), fingerprint, total=len(tasks), skipped=len(tasks) - len(pending))
    if run.skipped:
        say(f"resuming: {run.skipped} of {run.total} runs already in {out}")
    if pending:
        _execute(config, store, fingerprint, pending, fn, batch_size, scheduler, workers, processes, client, run, say)
    if outputs:
        from warp_lattice.experiment.outputs import write_outputs

        run.outputs = write_outputs(store, fingerprint, device=config.device, progress=say, ablations=ablations)
    run.wall_s = time.perf_counter() - t0
    return run


def _execute(config, store, fingerprint, pending, fn, batch_size, scheduler, workers, processes, client, run, say):
    from distributed import as_completed

    own = client is None
    cluster = None
    if own:
        devices = [] if scheduler else local_devices(config.device, workers)
        if devices and processes:
            warm_kernel_cache(devices[0])
        client, cluster = open_client(scheduler, devices, processes=processes)
    batches = make_batches(pending, batch_size or _auto_batch_size(fn, len(pending), client, config.device),
                           mix_counts=fn is simulate_worlds)
    done = run.skipped
    try:
        futures = {client.submit(execute_batch, b, config, fn, fingerprint, pure=False): b for b in batches}
        for fut in as_completed(futures):
            batch = futures[fut]
            try:
                records = fut.result()
            except Exception as exc:  # the batch stays pending; a later --resume retries it
                keys = ", ".join(t.key for t in batch)
                run.failed.append(f"{keys}: {type(exc).__name__}: {exc}")
                say(f"FAILED {keys}: {type(exc).__name__}: {exc}")
                continue
            for rec in records:
                if rec.get("fault"):  # not stored: a later --resume runs it again
                    msg = f"{rec['task']['nodes']} nodes seed {rec['task']['seed']}: {rec['fault'].get('message')}"
                    run.failed.append(msg)
                    say(f"FAILED {msg}")
                    continue
                store.write(rec)
                done += 1
                run.ran += 1
                t = rec["task"]
                if not rec.get("converged"):
                    run.not_converged.append(f"n{t['nodes']} seed {t['seed']} ({rec.get('phase')})")
                say(f"[{done}/{run.total}] {t['nodes']:>4} nodes seed {t['seed']:<3} "
                    f"{'converged' if rec.get('converged') else 'NOT converged (' + str(rec.get('phase')) + ')'} "
                    f"{rec.get('iterations')} it, {rec.get('wall_time_s', 0):.1f} s + "
                    f"{rec.get('analysis_time_s', 0):.1f} s analysis on {rec['worker']['name']}")
    finally:
        if own:
            close_local(client, cluster)


MAX_AUTO_BATCH = 512
"""Largest automatic batch: bounds the runs redone when an interrupted batch is retried."""


def _auto_batch_size(fn, pending: int, client, device: str) -> int:
    """For ``worlds``: on a GPU one batch per worker (the most worlds per launch); on the CPU about
    :data:`CPU_BATCHES_PER_WORKER` batches a worker, since a batch steps until its longest world ends and a CPU gains
    little from wider launches. Else 1."""
    if fn is not simulate_worlds:
        return 1
    try:
        workers = max(len(client.scheduler_info().get("workers", {})), 1)
    except Exception:  # an unusual client: be conservative
        workers = 1
    per_worker = CPU_BATCHES_PER_WORKER if str(device).startswith("cpu") else 1
    return max(1, min(-(-pending // (workers * per_worker)), MAX_AUTO_BATCH))


CPU_BATCHES_PER_WORKER = 10
"""Batches a CPU worker gets by default: the 410-run population on 2 workers took 258 s in 2 batches and 210 s in
21 at the ``fast`` preset (bench/NOTES.md, "Batches on the CPU"), and a batch's runs are reported when it ends."""


def warm_kernel_cache(device: str) -> None:
    """Compile the simulation and gravity-test kernels once here, so new worker processes only load them."""
    from warp_lattice.analysis.references import reference_lattice
    from warp_lattice.analysis.structure import dynamic_gravity_test
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.engine.simulate_batch import simulate_batch
    from warp_lattice.scene.registry import load_scene

    scene = load_scene("cube").replace(simulation={"nodes": 8, "max_iterations": 3})
    simulate(scene, device)
    simulate_batch([scene], device, handle_signals=False)
    dynamic_gravity_test(reference_lattice("scp", 1000.0, per_side=2), device=device, iterations=2)
