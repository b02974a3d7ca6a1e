"""The step does not make energy: two nodes closer than l0 part no faster than the force law allows.

The step is t = x + v, v += F(t), x += v, v *= damping. For a pair the relative coordinate sees a stiffness 2k, and
the linear step is stable only for 2k < 1 + 1 / (1 + 2 damping) (1.34 at 0.95): above it a pair that meets is
thrown apart faster than it came, and a lattice that a jam kick scattered into a few pairs (mean valence < 1, where
k = 1 / mean valence is held at 1 / ``min_mean_valence``) boils for ever instead of condensing again.
"""

import numpy as np
import pytest

from warp_lattice.engine.iteration import StepConstants
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.scene.params import SimulationParams
from warp_lattice.scene.registry import load_scene


def exit_speed(device, min_mean_valence, gap):
    """Relative speed (over l0) of two nodes released at rest ``gap`` l0 apart, once they no longer interact."""
    env = load_scene("cube").envelope
    sim = SimulationParams(min_mean_valence=min_mean_valence)
    l0 = 100.0
    pts = np.array([[-0.5 * gap * l0, 0.0, 0.0], [0.5 * gap * l0, 0.0, 0.0]])
    stepper = Stepper.one(LatticeState(pts, device, 16), env, StepConstants.of(sim, l0), reorder_every=0)
    mean_valence = 1.0  # one spring, two nodes: what the run would pass
    for _ in range(200):
        stepper.step_one(l0, 1e9, mean_valence)
        x = stepper.state.x.numpy().astype(np.float64)
        if np.linalg.norm(x[1] - x[0]) > sim.c_D * l0:
            v = stepper.state.v.numpy().astype(np.float64)
            return float(np.linalg.norm(v[1] - v[0])) / l0 / sim.damping
    raise AssertionError("the pair never parted")


@pytest.mark.parametrize("gap", [0.5, 0.8])
def test_a_pair_parts_without_gaining_energy(device, gap):
    k = 1.0 / max(1.0, SimulationParams().min_mean_valence)
    bound = (1.0 - gap) * np.sqrt(2.0 * k)  # the undamped, continuous pair: all its spring energy as motion
    assert exit_speed(device, SimulationParams().min_mean_valence, gap) <= bound


def test_the_old_guard_made_a_pair_part_faster_than_it_could():
    """The reason for the default: at min_mean_valence = 1 (k = 1 for a lone pair) the step adds energy."""
    assert exit_speed("cpu", 1.0, 0.5) > 1.2 * 0.5 * np.sqrt(2.0)
