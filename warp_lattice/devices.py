"""Device names: validated once, before anything is allocated."""

from __future__ import annotations

import os
import sys

from warp_lattice.errors import DeviceError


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
