"""Dask distributed: the client the runner submits to, and which device a worker runs on.

* ``--scheduler ADDRESS``: connect to a running Dask scheduler (``dask scheduler``, with workers
  started as ``WARP_LATTICE_DEVICE=cuda:1 dask worker ADDRESS --nthreads 1``).
* Otherwise a local cluster: **one worker process per device**, each with
  :data:`THREADS_PER_WORKER` thread (one simulation at a time per device: Warp serialises
  launches on a device anyway, and one run per process keeps memory and cores predictable).
  For ``--device cuda`` that is one worker per visible GPU (``cuda:0`` ... ``cuda:K-1``); for
  ``cuda:K`` one worker on that GPU; for ``cpu`` one worker, or ``workers`` of them (the CPU is
  one device, but its cores can run several single-threaded simulations side by side).
* ``processes=False`` (tests): the workers are threads of this process (no Warp start-up or
  kernel loading per process), then all on ``config.device``.

A worker's device: a process worker of the local cluster gets ``WARP_LATTICE_DEVICE`` in its
environment; :func:`worker_device` maps the generic ``cuda`` to it.
"""

from __future__ import annotations

import logging
import os

from warp_lattice.errors import DeviceError, ParamError

THREADS_PER_WORKER = 1
"""Threads of each local worker: one task (one batch of simulations) at a time."""

DEVICE_ENV = "WARP_LATTICE_DEVICE"
"""Environment variable naming the device of a worker (set on local process workers)."""

_BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def worker_env(device: str, workers: int, cpus: int | None = None) -> dict[str, str]:
    """Environment of a local process worker: its device, and BLAS threads for its share of the host's cores
    (``cpus // workers``, at least 1): two CPU workers on two cores get one each, one GPU worker gets every
    core for the analyses' dense linear algebra."""
    share = max(1, (cpus or os.cpu_count() or 1) // max(workers, 1))
    return {DEVICE_ENV: device, **dict.fromkeys(_BLAS_THREAD_VARS, str(share))}


def worker_device(requested: str) -> str:
    """The device this worker runs ``requested`` on: ``cuda`` -> the worker's own GPU, else as asked."""
    own = os.environ.get(DEVICE_ENV, "").strip()
    if requested.strip() == "cuda" and own.startswith("cuda"):
        return own
    return requested


def local_devices(device: str, workers: int | None) -> list[str]:
    """One device name per local worker for ``--device`` (see the module docstring)."""
    device = device.strip()
    if device == "cpu":
        n = 1 if workers is None else int(workers)
        if n < 1:
            raise DeviceError(f"--workers must be at least 1 (got {n})")
        return ["cpu"] * n
    from warp_lattice.devices import resolve_device

    resolve_device(device)  # a clear error where it does not exist
    if device == "cuda":
        import warp as wp

        gpus = [f"cuda:{k}" for k in range(wp.get_cuda_device_count())]
        return gpus[: workers] if workers else gpus
    return [device] * (1 if workers is None else int(workers))


def start_local_cluster(devices: list[str], processes: bool = True, threads_per_worker: int = THREADS_PER_WORKER):
    """A ``distributed.SpecCluster`` on this machine: one worker per entry of ``devices``.

    Workers are named ``cpu-0``, ``cuda:1-0``...; process workers get ``WARP_LATTICE_DEVICE``
    and their share of the cores for BLAS in their environment (:func:`worker_env`). The dashboard is off.
    """
    from distributed import Nanny, Scheduler, SpecCluster, Worker

    protocol = "tcp://" if processes else "inproc://"
    host = "127.0.0.1" if processes else None
    scheduler = {"cls": Scheduler, "options": {"host": host, "port": 0, "protocol": protocol, "dashboard": False,
                                               "dashboard_address": None}}
    workers = {}
    for k, dev in enumerate(devices):
        opts = {"nthreads": threads_per_worker, "host": host, "protocol": protocol, "dashboard": False,
                "memory_limit": 0}
        if processes:
            opts["env"] = {**worker_env(dev, len(devices)), "DASK_LOGGING__DISTRIBUTED": "warning"}
            opts["silence_logs"] = logging.WARNING
        workers[f"{dev}-{k}"] = {"cls": Nanny if processes else Worker, "options": opts}
    return SpecCluster(workers=workers, scheduler=scheduler, silence_logs=logging.WARNING)


def _quiet_worker() -> None:
    """In a worker process: its distributed logger at CRITICAL (run on every worker just before its local cluster
    closes)."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def close_local(client, cluster) -> None:
    """Close a client and the local cluster it runs on. The workers are hushed first: a worker whose heartbeat
    meets a scheduler already closing logs the failure with a traceback, although every run is done and stored."""
    if cluster is not None:
        try:
            client.run(_quiet_worker)
        except Exception:  # (a worker already gone: nothing to hush)
            pass
    client.close()
    if cluster is not None:
        cluster.close()


SCHEDULER_TIMEOUT_S: float | None = None
"""Seconds to wait for a given ``--scheduler`` before a one-line error; None: Dask's own
(``distributed.comm.timeouts.connect``, 30 s unless configured)."""


def open_client(scheduler: str | None, devices: list[str], processes: bool = True):
    """``(client, cluster)``: connected to ``scheduler``, or to a new local cluster (``cluster`` not None)."""
    from distributed import Client

    if scheduler:
        try:
            wait = {} if SCHEDULER_TIMEOUT_S is None else {"timeout": SCHEDULER_TIMEOUT_S}
            return Client(scheduler, **wait), None
        except (OSError, ValueError, TypeError) as exc:  # unreachable (OSError, timeouts) or not an address
            detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ParamError(f"cannot connect to the scheduler {scheduler!r}: {detail}") from None
    cluster = start_local_cluster(devices, processes=processes)
    return Client(cluster), cluster
