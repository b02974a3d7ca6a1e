"""Warp's deterministic mode bounds the slot-counter calls of one thread: a node with more springs than the
bound raises in Warp, and the spring build doubles the bound and launches again; it never loses a spring."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import springs

from warp_lattice import devices, iteration
from warp_lattice.envelope import primitive_envelope
from warp_lattice.errors import CapacityError
from warp_lattice.iteration import StepConstants, Stepper
from warp_lattice.state import LatticeState

RAN_OUT = "Deterministic mode cannot run kernel 'k'. Cause: at least one thread made more atomic_add() calls than " \
          "the temporary per-thread limit. Fix: set deterministic_max_records to a safe upper bound"


@pytest.fixture
def records_option():
    """Restore the springs module's record bound (setting it only marks the module; nothing compiles here)."""
    before = wp.get_module_options(module=springs).get("deterministic_max_records", 0)
    yield
    wp.set_module_options({"deterministic_max_records": before}, module=springs)


def test_the_bound_doubles_up_to_its_limits(records_option):
    wp.set_module_options({"deterministic_max_records": 0}, module=springs)
    first = devices.DETERMINISTIC_RECORDS
    assert devices.deterministic_records() == first
    assert devices.more_deterministic_records(1000, first) == 2 * first
    assert wp.get_module_options(module=springs)["deterministic_max_records"] == 2 * first
    # a second stepper whose launches still had the old bound relaunches with the new one: no second doubling
    assert devices.more_deterministic_records(1000, first) == 2 * first
    wp.set_module_options({"deterministic_max_records": devices.MAX_DETERMINISTIC_RECORDS}, module=springs)
    with pytest.raises(CapacityError, match="than the 4096 records") as err:
        devices.more_deterministic_records(1000, devices.MAX_DETERMINISTIC_RECORDS)
    assert "\n" not in str(err.value)
    wp.set_module_options({"deterministic_max_records": 64}, module=springs)
    with pytest.raises(CapacityError, match="20,000,000 nodes x 128 records a node pass"):
        devices.more_deterministic_records(20_000_000, 64)


def test_only_running_out_of_records_is_retried():
    assert devices.records_ran_out(wp.WarpDeterminismError(RAN_OUT))
    assert devices.records_ran_out(wp.WarpDeterminismError(
        "Cause: array 'edge_count' recorded 900 atomic_add() calls, but temporary storage has room for 800."))
    assert not devices.records_ran_out(wp.WarpDeterminismError(
        "Deterministic mode cannot allocate temporary storage for array 'edge_count'."))


def _stepper(pts, device, force_pass):
    state = LatticeState(pts, device, edge_capacity=4 * len(pts))
    return Stepper(state, primitive_envelope("box", 1000.0), StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0),
                   force_pass=force_pass)


@pytest.mark.parametrize("force_pass", ["scatter", "gather"])
def test_a_refused_spring_build_is_launched_again(device, monkeypatch, force_pass):
    """The first launch raises as Warp does when a thread outgrows its records: the step doubles the bound,
    records its launches again (the relaunch is a new launch) and gives the springs of an undisturbed step.
    The scatter pass builds springs every iteration; the gather pass writes them from its list on demand."""
    pts = np.random.default_rng(5).uniform(-500, 500, (200, 3))
    calls = []
    monkeypatch.setattr(iteration, "more_deterministic_records", lambda n, seen: calls.append((n, seen)) or 64)
    a, b = _stepper(pts, device, force_pass), _stepper(pts, device, force_pass)
    used = []

    def refuse_first(launch):
        def launch_once_refused():
            used.append(id(launch))
            if len(used) == 1:
                raise wp.WarpDeterminismError(RAN_OUT)
            launch()
        return launch_once_refused

    record = b._record
    name = "_springs" if force_pass == "scatter" else "_list_springs"

    def record_again():
        record()
        getattr(b, name).launch = refuse_first(getattr(b, name).launch)

    b._record = record_again
    record_again()
    sa, sb = a.step(180.0, 500.0, 0.0), b.step(180.0, 500.0, 0.0)
    springs_a, springs_b = a.springs_now(), b.springs_now()
    assert calls == [(200, devices.deterministic_records())]
    assert len(used) >= 2 and used[1] != used[0]  # relaunched from the launches recorded after the failure
    assert sa.springs == sb.springs > 0
    np.testing.assert_array_equal(springs_a, springs_b)


def test_other_determinism_errors_are_not_swallowed(device):
    b = _stepper(np.random.default_rng(5).uniform(-500, 500, (50, 3)), device, "scatter")

    def broken():
        raise wp.WarpDeterminismError("Deterministic mode cannot allocate temporary storage for array 'edge_count'.")

    b._springs.launch = broken
    with pytest.raises(wp.WarpDeterminismError, match="cannot allocate"):
        b.step(180.0, 500.0, 0.0)


@pytest.mark.skipif(wp.get_cuda_device_count() == 0, reason="needs a CUDA device (the CPU ignores the mode)")
def test_real_deterministic_mode_on_cuda(records_option):
    """Deterministic mode with a bound of 1 record a thread: Warp refuses, the bound doubles until the springs
    fit, and the run is the run of mode off (springs, valences) and repeats itself bit for bit."""
    pts = np.random.default_rng(8).uniform(-500, 500, (3000, 3))
    off = _stepper(pts, "cuda", "scatter")
    ref = [off.step(120.0, 500.0, 0.0) for _ in range(3)]
    ref_springs = off.springs_now()  # before the mode changes: recorded launches belong to the module they were
    del off  # recorded from, which a change of options replaces
    try:
        devices.set_deterministic("run-to-run")
        wp.set_module_options({"deterministic_max_records": 1}, module=springs)
        runs = []
        for _ in range(2):
            st = _stepper(pts, "cuda", "scatter")
            stats = [st.step(120.0, 500.0, 0.0) for _ in range(3)]
            runs.append((stats, st.state.positions(), st.springs_now()))
        assert devices.deterministic_records() > 1
    finally:
        devices.set_deterministic("off")
    assert [s.springs for s in runs[0][0]] == [s.springs for s in ref]
    assert [s.springs for s in runs[0][0]] == [s.springs for s in runs[1][0]]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    np.testing.assert_array_equal(runs[0][2], ref_springs)
