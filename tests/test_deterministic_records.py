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


@pytest.fixture
def records_option():
    """Restore the springs module's record bound (setting it only marks the module; nothing compiles here)."""
    before = wp.get_module_options(module=springs).get("deterministic_max_records", 0)
    yield
    wp.set_module_options({"deterministic_max_records": before}, module=springs)


def test_the_bound_doubles_up_to_its_limit(records_option):
    wp.set_module_options({"deterministic_max_records": 0}, module=springs)
    assert devices.more_deterministic_records() == 2 * devices.DETERMINISTIC_RECORDS
    assert wp.get_module_options(module=springs)["deterministic_max_records"] == 2 * devices.DETERMINISTIC_RECORDS
    wp.set_module_options({"deterministic_max_records": devices.MAX_DETERMINISTIC_RECORDS}, module=springs)
    with pytest.raises(CapacityError, match="than the 4096 records") as err:
        devices.more_deterministic_records()
    assert "\n" not in str(err.value)


def test_a_refused_spring_build_is_launched_again(device, monkeypatch):
    """The first launch raises as Warp does when a thread outgrows its records: the step doubles the bound,
    records its launches again and gives the springs of an undisturbed step."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(-500, 500, (200, 3))

    def stepper():
        state = LatticeState(pts, device, edge_capacity=4 * len(pts))
        return Stepper(state, primitive_envelope("box", 1000.0), StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0),
                       force_pass="scatter")

    calls = []
    monkeypatch.setattr(iteration, "more_deterministic_records", lambda: calls.append(1) or 64)
    a, b = stepper(), stepper()
    refused = []

    def refuse_first(launch):
        def launch_once_refused():
            if not refused:
                refused.append(1)
                raise wp.WarpDeterminismError("at least one thread made more atomic_add() calls than the limit")
            launch()
        return launch_once_refused

    record = b._record

    def record_again():  # the launches recorded again are the real ones, refused only the first time
        record()
        b._springs.launch = refuse_first(b._springs.launch)

    b._record = record_again
    record_again()
    sa, sb = a.step(180.0, 500.0, 0.0), b.step(180.0, 500.0, 0.0)
    assert calls == [1] and refused == [1]
    assert sa.springs == sb.springs > 0
    np.testing.assert_array_equal(a.springs_now(), b.springs_now())
