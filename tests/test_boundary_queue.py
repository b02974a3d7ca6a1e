"""The queued boundary response (the nodes that need a mesh query gathered first, then answered in a second
pass) is the one-pass response bit for bit: positions, velocities and clearances, iteration after iteration.
The scatter pass's float atomics sum in a varying order on a GPU, so on CUDA its case runs in Warp's
deterministic mode (without it two runs of the same pass already differ in the last bits)."""

import contextlib

import numpy as np
import pytest

from warp_lattice import devices, load_scene
from warp_lattice.iteration import StepConstants, Stepper, sample_inside
from warp_lattice.scale import run_scale
from warp_lattice.state import STAT_QUEUED, LatticeState


@pytest.mark.parametrize("scene_name,force_pass,skin", [("cube", "gather", 0.25), ("torus", "gather", 0.25),
                                                         ("dumbbell", "gather", 0.25), ("torus", "gather", 0.0),
                                                         ("dumbbell", "scatter", 0.0)],
                         ids=["cube", "torus", "dumbbell", "torus-grid", "dumbbell-scatter"])
def test_queued_response_is_the_one_pass_response(device, scene_name, force_pass, skin):
    """Every force path (Verlet list, hash grid, scatter) seeds the queue's count before the boundary."""
    ordered = force_pass == "scatter" and str(device).startswith("cuda")
    with _deterministic() if ordered else contextlib.nullcontext():
        _compare_one_pass_and_queued(device, scene_name, force_pass, skin)


@contextlib.contextmanager
def _deterministic():
    """Warp's run-to-run deterministic mode for the block (Steppers made inside it record its modules)."""
    try:
        devices.set_deterministic("run-to-run")
        yield
    finally:
        devices.set_deterministic("off")


def _compare_one_pass_and_queued(device, scene_name, force_pass, skin):
    n = 400
    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": 3})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          sc.spacing)
    pos = sample_inside(env, n, np.random.default_rng(3), device)
    one, two = (Stepper(LatticeState(pos, device, 16 * n), env, const, force_pass=force_pass, verlet_skin=skin,
                        reorder_every=4, boundary_queue=q) for q in (False, True))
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
        sa, sb = one.step(l0, pad, mv[0]), two.step(l0, pad, mv[1])
        assert sa == sb
        queued.append(int(two.state.stats.numpy()[STAT_QUEUED]))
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

    from warp_lattice.iteration import QUEUE_MIN_NODES, queue_by_default

    dev = wp.get_device(device)
    assert queue_by_default(dev, QUEUE_MIN_NODES) == dev.is_cuda
    assert not queue_by_default(dev, QUEUE_MIN_NODES - 1)
    scene = load_scene("cube").replace(simulation={"nodes": 50, "seed": 1})
    env, sim = scene.envelope, scene.params.simulation
    sc = run_scale(scene.params, env.volume)
    const = StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy,
                          sc.spacing)
    pos = sample_inside(env, 50, np.random.default_rng(1), device)
    made = {q: Stepper(LatticeState(pos, device, 800), env, const, boundary_queue=q).boundary_queue
            for q in (None, True, False)}
    assert made == {None: False, True: True, False: False}
