"""One iteration: host wrappers launching the kernels in order, nothing else.

    t = x + v -> hash grid on t -> springs (regrow and redo on overflow) -> forces into v
    -> boundary and pad response into v -> x += v, v *= damping -> valence range
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .envelope import Envelope
from .kernels import boundary, forces, integrate, reduce, springs
from .state import STAT_MAX_VALENCE, STAT_MIN_VALENCE, STAT_SPRINGS, LatticeState

FEATURE_EPS = 1e-3
"""Barycentric weight under which the closest point counts as near an edge or a vertex (the winding number decides
there); far above float32 noise."""
BOUNDARY_ROUNDS = 8
"""Alternating pad/mesh projections per node at most (1 unless the node is at the pad and a wall)."""


@dataclass(frozen=True)
class IterationStats:
    """What one iteration reports to the controller."""

    springs: int
    min_valence: int
    max_valence: int
    max_speed: float


@dataclass(frozen=True)
class StepConstants:
    """Constants of the iteration, scene units."""

    c_D: float
    attraction_ratio: float
    damping: float
    min_mean_valence: float
    winding_accuracy: float
    spacing: float
    sign_mode: int = 0
    """0: face normal inside faces, winding number near edges and vertices (default); 1: winding number."""


def grid_dimensions(extent: np.ndarray, cell: float, n: int) -> tuple[int, int, int]:
    """Hash-grid cells per axis covering ``extent`` at ``cell`` width, at most ~4N + 64 cells in all.

    The grid wraps cells modulo its dimensions: fewer cells alias distant nodes into one
    bucket (more candidates, still exact after the distance test), so dimensions follow
    the envelope, capped so the grid's memory stays proportional to N.
    """
    dims = np.maximum(np.ceil(np.asarray(extent) / max(cell, 1e-30)).astype(np.int64) + 1, 1)
    budget = 4 * n + 64
    while int(np.prod(dims)) > budget:
        dims = np.maximum((dims * 0.8).astype(np.int64), 1)
    return int(dims[0]), int(dims[1]), int(dims[2])


class Stepper:
    """Owns the hash grid and the mesh of a run and advances a :class:`LatticeState`.

    Every kernel launch is recorded once (``wp.launch(..., record_cmd=True)``) and replayed
    with only its scalars changed, which keeps the host's cost per iteration small; the
    launches that read the spring buffer are recorded again when it grows.
    """

    def __init__(self, state: LatticeState, envelope: Envelope, constants: StepConstants):
        self.state = state
        self.const = constants
        self.device = state.device
        self.mesh = envelope.warp_mesh(self.device)
        lo, hi = envelope.bounds
        self.max_dist = float(4.0 * np.linalg.norm(hi - lo) + 1.0)
        self.grid = wp.HashGrid(*grid_dimensions(hi - lo, constants.spacing, state.n), device=self.device)
        self.up = wp.vec3(0.0, 0.0, 1.0)
        self.pad_tolerance = 1e-6 * float(np.linalg.norm(hi - lo))
        self._stats_init = wp.array(np.array([0, np.iinfo(np.int32).max, 0], dtype=np.int32), dtype=wp.int32,
                                    device=self.device)
        self.last = IterationStats(0, 0, 0, 0.0)
        self._record()

    def _record(self) -> None:
        s, c, d = self.state, self.const, self.device

        def rec(kernel, dim, inputs):
            return wp.launch(kernel, dim, inputs=inputs, device=d, record_cmd=True)

        self._predict = rec(integrate.predict_positions, s.n, [s.x, s.v, s.t])
        self._springs = rec(springs.build_springs, s.n, [self.grid.id, s.t, 0.0, s.edges, s.stats, s.valence])
        self._forces = rec(forces.accumulate_spring_forces, 1, [s.t, s.edges, 0.0, 0.0, 0.0, 0.0, s.f])
        self._add_forces = rec(forces.add_forces_to_velocity, s.n, [s.f, s.v])
        self._boundary = rec(boundary.respond_to_boundary, s.n,
                             [self.mesh.id, s.x, s.v, s.clearance, self.up, 0.0, self.max_dist,
                              FEATURE_EPS, c.winding_accuracy, c.sign_mode, BOUNDARY_ROUNDS, self.pad_tolerance])
        self._move = rec(integrate.move_and_damp, s.n, [s.x, s.v, c.damping, s.max_speed])
        self._valence_range = rec(reduce.valence_range, s.n, [s.valence, s.stats])
        self._recorded_edges = s.edges

    def predict(self) -> None:
        self._predict.launch()

    def rebuild_springs(self, threshold: float) -> int:
        """Springs between temporary positions within ``threshold``; regrows the buffer on overflow."""
        s = self.state
        self.grid.build(s.t, max(threshold, 0.5 * self.const.spacing))
        while True:
            wp.copy(s.stats, self._stats_init)
            self._springs.set_param_at_index(2, threshold)
            self._springs.launch()
            count = int(s.stats.numpy()[STAT_SPRINGS])
            if count <= s.edge_capacity:
                return count
            s.grow_edges(count)
            self._record()

    def apply_spring_forces(self, count: int, l0: float, threshold: float, mean_valence: float) -> None:
        """f = sum of spring forces (k = 1 / max(mean valence, guard)); v += f."""
        s, c = self.state, self.const
        k = 1.0 / max(mean_valence, c.min_mean_valence)
        s.f.zero_()
        if count:
            launch = self._forces
            launch.set_dim(count)
            for index, value in ((2, l0), (3, threshold), (4, k), (5, c.attraction_ratio * k)):
                launch.set_param_at_index(index, value)
            launch.launch()
        self._add_forces.launch()

    def apply_boundary(self, pad_height: float) -> None:
        self._boundary.set_param_at_index(BOUNDARY_PAD_INDEX, pad_height)
        self._boundary.launch()

    def move(self) -> float:
        s = self.state
        s.max_speed.zero_()
        self._move.launch()
        self._valence_range.launch()
        return float(s.max_speed.numpy()[0])

    def kick(self, sigma: float, seed: int) -> None:
        """Add a Gaussian velocity (std ``sigma`` per axis) to every node."""
        s = self.state
        wp.launch(integrate.gaussian_kick, s.n, inputs=[s.v, sigma, seed], device=self.device)

    def step(self, l0: float, pad_height: float, mean_valence: float) -> IterationStats:
        """One full iteration at rest length ``l0`` with the pad at ``pad_height``."""
        threshold = self.const.c_D * l0
        self.predict()
        count = self.rebuild_springs(threshold)
        self.apply_spring_forces(count, l0, threshold, mean_valence)
        self.apply_boundary(pad_height)
        speed = self.move()
        st = self.state.stats.numpy()
        self.last = IterationStats(count, int(st[STAT_MIN_VALENCE]), int(st[STAT_MAX_VALENCE]), speed)
        return self.last


BOUNDARY_PAD_INDEX = 5
"""Position of ``pad_height`` among ``respond_to_boundary``'s arguments."""


def sample_inside(envelope: Envelope, n: int, rng: np.random.Generator, device, winding_accuracy: float = 2.0,
                  sign_mode: int = 0) -> np.ndarray:
    """(n, 3) float64 positions uniform in the envelope's volume (rejection in the bounding box).

    Candidates come from ``rng`` on the host, so the same seed gives the same positions on
    every device; the inside test is the winding-number kernel.
    """
    lo, hi = envelope.bounds
    fill = max(envelope.volume / float(np.prod(hi - lo)), 1e-6)
    mesh = envelope.warp_mesh(device)
    max_dist = float(4.0 * np.linalg.norm(hi - lo) + 1.0)
    out: list[np.ndarray] = []
    have = 0
    while have < n:
        batch = int(math.ceil((n - have) / fill * 1.2)) + 16
        pts = (lo + rng.random((batch, 3)) * (hi - lo)).astype(np.float32).astype(np.float64)
        inside = wp.zeros(batch, dtype=wp.int32, device=device)
        wp.launch(boundary.classify_inside, batch,
                  inputs=[mesh.id, wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device),
                          max_dist, FEATURE_EPS, winding_accuracy, sign_mode], outputs=[inside], device=device)
        keep = pts[inside.numpy().astype(bool)]
        out.append(keep)
        have += len(keep)
    return np.concatenate(out)[:n]
