"""Device names: validated once, before anything is allocated."""

from __future__ import annotations

import os
import sys

from .errors import DeviceError


def resolve_device(name: str | None):
    """The Warp device for ``name`` (cpu, cuda, cuda:N); a clear error where it does not exist."""
    import warp as wp

    name = (name or "cpu").strip()
    if name != "cpu" and not name.startswith("cuda"):
        raise DeviceError(f"unknown device {name!r}: use cpu, cuda or cuda:N")
    _init_warp()
    if name.startswith("cuda"):
        if wp.get_cuda_device_count() == 0:
            raise DeviceError(f"device {name!r} asked for, but no CUDA device is available on this machine")
        try:
            return wp.get_device(name)
        except Exception:
            raise DeviceError(
                f"device {name!r} does not exist: {wp.get_cuda_device_count()} CUDA device(s) here") from None
    return wp.get_device("cpu")


_NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


def _init_warp() -> None:
    """``wp.init()`` with Warp's greeting off; on a machine without a CUDA driver, Warp's native
    notice about it (written straight to file descriptor 2) is dropped, everything else kept."""
    import warp as wp

    if os.environ.get("WARP_LATTICE_VERBOSE"):
        wp.init()
        return
    wp.config.log_level = wp.LOG_WARNING
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        for line in tmp.read().decode(errors="replace").splitlines(keepends=True):
            if _NO_DRIVER not in line:
                sys.stderr.write(line)


DETERMINISTIC_MODES = ("off", "run-to-run", "gpu-to-gpu")


def set_deterministic(mode: str) -> None:
    """Warp's deterministic mode for every kernel module of the package: ``off``, ``run-to-run`` or ``gpu-to-gpu``.

    It applies to the modules with order-dependent atomics: ``forces`` (the scatter pass's float
    atomic adds) and ``springs`` (the spring buffer's slot counter). The other kernels' atomics are
    integer sums and min/max, exact in any order (and written as read-then-atomic, which Warp's
    deterministic mode does not compile). The default gather pass needs no float atomics (its force
    sums are fixed point), and the CPU runs kernels serially, so neither changes. Modules are
    recompiled with the option (cached per option).
    """
    import warp as wp

    from .kernels import forces, springs

    if mode not in DETERMINISTIC_MODES:
        raise DeviceError(f"unknown deterministic mode {mode!r}: use one of {', '.join(DETERMINISTIC_MODES)}")
    value = {"off": wp.DeterministicMode.NOT_GUARANTEED, "run-to-run": wp.DeterministicMode.RUN_TO_RUN,
             "gpu-to-gpu": wp.DeterministicMode.GPU_TO_GPU}[mode]
    for module in (forces, springs):
        wp.set_module_options({"deterministic": value}, module=module)
    if mode != "off":
        wp.set_module_options({"deterministic_max_records": DETERMINISTIC_RECORDS}, module=springs)


DETERMINISTIC_RECORDS = 32
"""Slot-counter calls one thread of the spring builds (``springs.build_springs``, ``springs_from_candidates``) may
make in deterministic mode (its springs to higher-numbered nodes), at first. Warp sizes its temporary records per
thread from this bound, as its static analysis cannot bound the loops over a node's neighbours; a node with more
raises ``WarpDeterminismError``, and ``more_deterministic_records`` doubles the bound for the relaunch."""
MAX_DETERMINISTIC_RECORDS = 4096
DETERMINISTIC_STORAGE = 2**31 - 1
"""Most temporary records of one deterministic launch (Warp's limit): nodes x the per-thread bound."""


def deterministic_records() -> int:
    """The springs module's per-thread record bound now (what a launch recorded now is compiled with)."""
    import warp as wp

    from .kernels import springs

    return int(wp.get_module_options(module=springs).get("deterministic_max_records", 0)) or DETERMINISTIC_RECORDS


def records_ran_out(error: Exception) -> bool:
    """Whether a ``WarpDeterminismError`` says a thread made more slot-counter calls than its bound."""
    text = str(error)
    return "per-thread limit" in text or "temporary storage has room" in text


def more_deterministic_records(nodes: int, seen: int) -> int:
    """The bound to relaunch with after a spring build of ``nodes`` threads, compiled with bound ``seen``, ran out.

    Doubles the springs module's bound (it recompiles) unless another launch already raised it past ``seen``.
    Raises ``CapacityError`` past ``MAX_DETERMINISTIC_RECORDS`` (a node with that many springs is a lattice
    collapsed onto itself) or where nodes x the bound passes Warp's temporary storage.
    """
    import warp as wp

    from .errors import CapacityError
    from .kernels import springs

    now = deterministic_records()
    if now > seen:
        return now
    if now >= MAX_DETERMINISTIC_RECORDS:
        raise CapacityError(f"deterministic mode: a node has more springs to later nodes than the {now} records "
                            "Warp may keep per thread; run without --deterministic")
    if nodes * 2 * now > DETERMINISTIC_STORAGE:
        raise CapacityError(f"deterministic mode: {nodes:,} nodes x {2 * now} records a node pass the "
                            f"{DETERMINISTIC_STORAGE:,} temporary records Warp keeps for one launch; "
                            "run without --deterministic")
    wp.set_module_options({"deterministic_max_records": 2 * now}, module=springs)
    return 2 * now
