"""The queued boundary response (the nodes that need a mesh query gathered first, then answered in a second
pass) is the one-pass response bit for bit: positions, velocities and clearances, iteration after iteration."""

import numpy as np
import pytest

from warp_lattice import load_scene
from warp_lattice.iteration import StepConstants, Stepper, sample_inside
from warp_lattice.scale import run_scale
from warp_lattice.state import STAT_QUEUED, LatticeState


@pytest.mark.parametrize("scene_name,force_pass,skin", [("cube", "gather", 0.25), ("torus", "gather", 0.25),
                                                         ("dumbbell", "gather", 0.25), ("torus", "gather", 0.0),
                                                         ("dumbbell", "scatter", 0.0)],
                         ids=["cube", "torus", "dumbbell", "torus-grid", "dumbbell-scatter"])
def test_queued_response_is_the_one_pass_response(device, scene_name, force_pass, skin):
    """Every force path (Verlet list, hash grid, scatter) seeds the queue's count before the boundary."""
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
