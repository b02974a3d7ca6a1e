"""CPU and CUDA agree over the first 200 iterations of the same run (skipped without a GPU).

The two devices compile the same kernels with different compilers (fused multiply-adds, sqrt), so
positions differ in the last float32 bits from the first iteration on. The fixed-point force sums
do not depend on summation order, so that rounding is the only source of difference. The stated
tolerance: positions within 1e-3 of the node spacing after 200 iterations; at most 1 % of the
springs in one device's set and not in the other's, each of them a pair on the threshold (its
length after the move within 5 % of D: springs are judged on the temporary positions, before the
move); the logged spring counts within 1 %.
"""

import numpy as np
import pytest
import warp as wp

from warp_lattice.engine.simulate import simulate
from warp_lattice.scene.registry import load_scene

pytestmark = pytest.mark.skipif(wp.get_cuda_device_count() == 0, reason="needs a CUDA device")

ITERATIONS = 200


def _run(device: str):
    scene = load_scene("cube").replace(simulation={"nodes": 400, "seed": 7, "max_iterations": ITERATIONS},
                                       output={"every": 10})
    return simulate(scene, device, handle_signals=False)


def test_cpu_and_cuda_agree_over_200_iterations():
    a, b = _run("cpu"), _run("cuda:0")
    assert a.iterations == b.iterations == ITERATIONS
    la, lb = a.final.lattice, b.final.lattice
    spacing = a.scale.spacing
    assert np.abs(la.positions - lb.positions).max() <= 1e-3 * spacing
    sa = {tuple(e) for e in la.edges.tolist()}
    sb = {tuple(e) for e in lb.edges.tolist()}
    threshold = load_scene("cube").params.simulation.c_D * a.final.l0
    assert len(sa ^ sb) <= 0.01 * len(sa)
    for i, j in sa ^ sb:
        d = np.linalg.norm(la.positions[i] - la.positions[j])
        assert abs(d - threshold) <= 0.05 * threshold, (i, j, d, threshold)
    for ra, rb in zip(a.log, b.log, strict=True):
        assert abs(ra["springs"] - rb["springs"]) <= max(1, 0.01 * ra["springs"])
