"""Shared fixtures: Warp initialised once per test run, a device parameter (cpu; cuda when present)."""

import os

os.environ.setdefault("WARP_LATTICE_VERBOSE", "")


def _devices():
    import warp as wp

    from warp_lattice.devices import _init_warp

    _init_warp()
    devs = ["cpu"]
    if wp.get_cuda_device_count() > 0:
        devs.append("cuda:0")
    return devs


DEVICES = _devices()


def pytest_generate_tests(metafunc):
    if "device" in metafunc.fixturenames:
        metafunc.parametrize("device", DEVICES, ids=[f"device={d}" for d in DEVICES])
