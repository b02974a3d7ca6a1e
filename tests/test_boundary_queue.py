"""The queued boundary response (the nodes that need a mesh query gathered first, then answered in a second
pass) is the one-pass response bit for bit: positions, velocities and clearances, iteration after iteration, for
one world and for a batch of several."""

import numpy as np
import pytest

from warp_lattice import load_scene
from warp_lattice.engine.iteration import StepConstants, sample_inside
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper, WorldSpec
from warp_lattice.scene.scale import run_scale


@pytest.mark.parametrize("scene_name,skin", [("cube", 0.25), ("torus", 0.25), ("dumbbell", 0.25), ("torus", 0.0)],
                         ids=["cube", "torus", "dumbbell", "torus-skin0"])
def test_queued_response_is_the_one_pass_response(device, scene_name, skin):
    _compare_one_pass_and_queued(device, scene_name, skin)


def _compare_one_pass_and_queued(device, scene_name, skin):
    n = 400
    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": 3})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          sc.spacing)
    pos = sample_inside(env, n, np.random.default_rng(3), device)
    one, two = (Stepper.one(LatticeState(pos, device, 16 * n), env, const, verlet_skin=skin, reorder_every=4,
                            boundary_queue=q) for q in (False, True))
    assert two.boundary_queue and not one.boundary_queue
    top, bottom = float(env.bounds[1, 2]), float(env.bounds[0, 2])
    l0, mv = 0.2 * sc.spacing, [0.0, 0.0]
    queued = []
    for it in range(160):
        l0 = min(l0 * 1.02, 1.3 * sc.spacing)  # growth pushes nodes onto the surface
        pad = top - max(0, it - 60) * 0.004 * (top - bottom)  # then the pad comes down on them
        if it == 100:
            for st in (one, two):
                st.kick(0.3 * sc.spacing, 11)
        sa, sb = one.step_one(l0, pad, mv[0]), two.step_one(l0, pad, mv[1])
        assert sa == sb
        queued.append(int(two._queued.numpy()[0]))
        mv = [2.0 * sa.springs / n, 2.0 * sb.springs / n]
        for name in ("x", "v", "clearance"):
            np.testing.assert_array_equal(getattr(one.state, name).numpy(), getattr(two.state, name).numpy(), name)
    queued = np.array(queued)
    assert queued[0] == n  # clearances start at 0: every node is queried once
    assert queued[1:].max() < n and queued[60:].min() > 0  # then both passes had nodes, and the pad's came in
    assert queued.mean() < 0.8 * n


def test_queue_by_default_follows_device_and_size(device):
    """Not told, a Stepper queues on CUDA from QUEUE_MIN_NODES nodes and never on the CPU; told, it obeys."""
    import warp as wp

    from warp_lattice.engine.iteration import QUEUE_MIN_NODES, queue_by_default

    dev = wp.get_device(device)
    assert queue_by_default(dev, QUEUE_MIN_NODES) == dev.is_cuda
    assert not queue_by_default(dev, QUEUE_MIN_NODES - 1)
    scene = load_scene("cube").replace(simulation={"nodes": 50, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          sc.spacing)
    pos = sample_inside(env, 50, np.random.default_rng(1), device)
    made = {q: Stepper.one(LatticeState(pos, device, 800), env, const, boundary_queue=q).boundary_queue
            for q in (None, True, False)}
    assert made == {None: False, True: True, False: False}


def test_a_queued_batch_is_the_one_pass_batch(device):
    """Three worlds (two envelopes, each its own pad height), queued or not: the same lattices bit for bit."""
    scenes = [load_scene(name).replace(simulation={"nodes": n, "seed": 2}) for name, n in
              (("torus", 150), ("cube", 90), ("torus", 60))]
    specs, pads = [], []
    for k, sc in enumerate(scenes):
        env, sim = sc.envelope, sc.params.simulation
        scale = run_scale(sc.params, env.volume)
        const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence,
                              sim.winding_accuracy, scale.spacing)
        specs.append(WorldSpec(sample_inside(env, sim.nodes, np.random.default_rng(k), device), env, const))
        pads.append((float(env.bounds[1, 2]), float(env.bounds[0, 2]), scale.spacing))
    one, two = (Stepper(specs, device, 16 * 300, boundary_queue=q) for q in (False, True))
    sizes = np.array([150, 90, 60])
    mv = np.zeros(3)
    for it in range(120):
        l0 = np.array([min(0.2 * sp * 1.02 ** it, 1.3 * sp) for _, _, sp in pads])
        pad = np.array([top - max(0, it - 50) * 0.004 * (top - bottom) for top, bottom, _ in pads])
        sa, sb = one.step(l0, pad, mv), two.step(l0, pad, mv)
        for name in ("springs", "min_valence", "max_valence", "max_speed"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))
        mv = 2.0 * sa.springs / sizes
    assert int(two._queued.numpy()[0]) > 0
    for name in ("x", "v", "clearance"):
        np.testing.assert_array_equal(getattr(one.state, name).numpy(), getattr(two.state, name).numpy(), name)
