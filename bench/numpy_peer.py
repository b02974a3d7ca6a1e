"""The iteration as a NumPy/SciPy user would write it, timed beside Warp's CPU device.

    python bench/numpy_peer.py --sizes 1000,10000,100000 --json peer.json

The peer does the same work per iteration in the cube of side 1000: temporary positions,
springs from ``scipy.spatial.cKDTree.query_pairs(D)``, the thesis's force law scattered with
``np.add.at``, the cube (and the pad) by clipping, the move and damping, and the reductions
(min/max valence, max |v|). Both are timed from the same state: random positions settled by
``--settle`` Warp iterations at that l0 (a lattice on its way to equilibrium, as in a run; from
raw random positions every move is large and the Verlet list is rebuilt every iteration).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np
from scipy.spatial import cKDTree


class NumpyPeer:
    """One lattice in the cube [-500, 500]^3, float64, the same rules as the Warp iteration."""

    def __init__(self, x: np.ndarray, v: np.ndarray, c_D=1.15, attraction_ratio=0.025, damping=0.95, half=500.0):
        self.x = x.astype(np.float64).copy()
        self.v = v.astype(np.float64).copy()
        self.c_D, self.ratio, self.damping, self.half = c_D, attraction_ratio, damping, half

    def step(self, l0: float, pad: float, mean_valence: float) -> tuple[int, int, int, float]:
        D = self.c_D * l0
        t = self.x + self.v
        pairs = cKDTree(t).query_pairs(D, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        delta = t[i] - t[j]
        d = np.linalg.norm(delta, axis=1)
        k = 1.0 / max(mean_valence, 1.0)
        m = 0.5 * (l0 + D)
        s = np.where(d < l0, k * (l0 - d), np.where(d <= m, -self.ratio * k * (d - l0), -self.ratio * k * (D - d)))
        fi = (s / np.maximum(d, 1e-30))[:, None] * delta
        f = np.zeros_like(t)
        np.add.at(f, i, fi)
        np.add.at(f, j, -fi)
        self.v += f
        p = self.x + self.v
        lo = np.array([-self.half] * 3)
        hi = np.array([self.half, self.half, min(self.half, pad)])
        self.v = np.clip(p, lo, hi) - self.x
        self.x += self.v
        speed = float(np.sqrt((self.v**2).sum(axis=1)).max())
        self.v *= self.damping
        valence = np.bincount(pairs.ravel(), minlength=len(t))
        return len(pairs), int(valence.min()), int(valence.max()), speed


def time_peer(x, v, l0, iterations, warmup):
    peer = NumpyPeer(x, v)
    mv = 8.0
    for _ in range(warmup):
        e, *_ = peer.step(l0, 500.0, mv)
        mv = 2 * e / len(x)
    times = []
    for _ in range(iterations):
        t = time.perf_counter()
        e, *_ = peer.step(l0, 500.0, mv)
        times.append(time.perf_counter() - t)
        mv = 2 * e / len(x)
    return 1e3 * statistics.median(times), 2 * e / len(x)


def settled_state(x, l0, settle):
    """Positions and velocities after ``settle`` iterations at ``l0`` from ``x`` (Warp, CPU)."""
    st = _warp_stepper(x)
    mv = 0.0
    for _ in range(settle):
        mv = 2 * st.step_one(l0, 500.0, mv).springs / len(x)
    return st.state.positions(), st.state.velocities()


def _warp_stepper(x, v=None):
    import warp as wp

    from warp_lattice.engine.iteration import StepConstants
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper
    from warp_lattice.scene.envelope import primitive_envelope

    n = len(x)
    state = LatticeState(x, wp.get_device("cpu"), edge_capacity=8 * n)
    if v is not None:
        state.v.assign(v.astype(np.float32))
    const = StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 1000 / n ** (1 / 3))
    return Stepper.one(state, primitive_envelope("box", 1000.0), const)


def time_warp(x, v, l0, iterations, warmup):
    st = _warp_stepper(x, v)
    builds0 = st.list_builds
    mv = 8.0
    for _ in range(warmup):
        mv = 2 * st.step_one(l0, 500.0, mv).springs / len(x)
    times = []
    for _ in range(iterations):
        t = time.perf_counter()
        s = st.step_one(l0, 500.0, mv)
        times.append(time.perf_counter() - t)
        mv = 2 * s.springs / len(x)
    return 1e3 * statistics.median(times), mv, st.list_builds - builds0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--settle", type=int, default=300)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from warp_lattice.devices import resolve_device

    resolve_device("cpu")
    rows = []
    print(f"{'N':>8}  {'numpy ms/it':>12}  {'warp cpu ms/it':>15}  {'speed-up':>8}  {'valence np/wp':>14}  "
          f"{'list builds':>11}")
    for n in (int(float(s)) for s in args.sizes.split(",")):
        x = np.random.default_rng(1).uniform(-500, 500, (n, 3))
        l0 = 1.1 * 1000 / n ** (1 / 3)
        its = max(3, args.iterations if n <= 10**4 else args.iterations // 2)
        x, v = settled_state(x, l0, args.settle)
        np_ms, np_val = time_peer(x, v, l0, its, args.warmup)
        wp_ms, wp_val, builds = time_warp(x, v, l0, its, args.warmup)
        rows.append({"nodes": n, "device": "cpu", "numpy_ms_per_iteration": np_ms, "warp_ms_per_iteration": wp_ms,
                     "speedup": np_ms / wp_ms, "numpy_average_valence": np_val, "warp_average_valence": wp_val,
                     "ms_per_iteration": wp_ms, "node_iterations_per_s": n / (wp_ms * 1e-3),
                     "list_builds_while_timed": builds, "iterations_timed": its, "settle_iterations": args.settle})
        print(f"{n:>8}  {np_ms:12.3f}  {wp_ms:15.3f}  {np_ms / wp_ms:8.2f}  {np_val:6.2f}/{wp_val:6.2f}  {builds:>11}",
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
