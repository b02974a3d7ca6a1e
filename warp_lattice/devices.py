"""Device names: validated once, before anything is allocated."""

from __future__ import annotations

import os

from .errors import DeviceError


def resolve_device(name: str | None):
    """The Warp device for ``name`` (cpu, cuda, cuda:N); a clear error where it does not exist."""
    import warp as wp

    name = (name or "cpu").strip()
    if name != "cpu" and not name.startswith("cuda"):
        raise DeviceError(f"unknown device {name!r}: use cpu, cuda or cuda:N")
    if not os.environ.get("WARP_LATTICE_VERBOSE"):
        wp.config.log_level = wp.LOG_WARNING
    wp.init()
    if name.startswith("cuda"):
        if wp.get_cuda_device_count() == 0:
            raise DeviceError(f"device {name!r} asked for, but no CUDA device is available on this machine")
        try:
            return wp.get_device(name)
        except Exception:
            raise DeviceError(
                f"device {name!r} does not exist: {wp.get_cuda_device_count()} CUDA device(s) here") from None
    return wp.get_device("cpu")
