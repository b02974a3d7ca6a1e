"""What the iteration is made of, beside the stepper (:mod:`warp_lattice.engine.stepper`): its constants and statistics,
the force sums' fixed point, the Verlet list's validity and the boundary queue, the slot
sort, and the sampling of initial positions inside the envelope."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_lattice.engine.state import (
    LatticeState,
)
from warp_lattice.errors import EnvelopeError
from warp_lattice.kernels import boundary, reorder
from warp_lattice.scene.envelope import Envelope

FEATURE_EPS = 1e-3
"""Barycentric weight under which the closest point counts as near an edge or a vertex (the winding number decides
there); far above float32 noise."""
BOUNDARY_ROUNDS = 8
"""Alternating pad/mesh projections per node at most (1 unless the node is at the pad and a wall)."""


@dataclass(frozen=True)
class IterationStats:
    """What one iteration of one lattice reports: its springs, and the numbers the controller's rules read (the device
    controller reads them from the stepper's statistics rows, ``kernels/rows.py``; the plain reference of the tests
    from this record)."""

    springs: int
    min_valence: int
    max_valence: int
    max_speed: float
    """Largest |v| of the move, scene units per iteration."""
    below: int = 0
    """Nodes with a valence below ``band[0]``."""
    above: int = 0
    """Nodes with a valence above ``band[1]``."""
    band: tuple[int, int] = (3, 12)
    moving: int = 0
    """Nodes whose move was at least the rest speed (``StepConstants.rest_speed``; 0 where it is 0)."""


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
    strut_tolerance: float = 0.02
    """A spring exists only where its segment stays inside the envelope up to this fraction of l0 (< 0: no test)."""
    look_ahead: float = 1.0
    """The springs' positions are x + look_ahead v: 1, the temporary positions (the thesis's); 0, the current ones."""
    rest_speed: float = 0.0
    """Nodes moving at least this fast (scene units per iteration) are counted for the controller's still test
    (``controller.still_fraction``); 0: not counted."""
    strut_fade: float = 2.0
    """A strut's pull fades from the tolerance outside to none at strut_fade x the tolerance (1: all or nothing)."""

    @classmethod
    def of(cls, sim, spacing: float, rest_speed: float = 0.0) -> StepConstants:
        """The constants of a run's :class:`~warp_lattice.scene.params.SimulationParams` at node ``spacing``."""
        return cls(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence, sim.winding_accuracy, spacing,
                   sim.sign_mode, sim.strut_tolerance if sim.struts_inside else -1.0,
                   1.0 if sim.spring_positions == "temporary" else 0.0, rest_speed, sim.strut_fade)


CONCAVE_REACH = 1.6
"""The strut test's concave region is found for segments up to this many c_D spacings long (longer ones, as in
runs of a few nodes, are tested wherever they are near the surface)."""


def concave_reach(constants: StepConstants) -> float:
    """The longest segment, scene units, the concave region of the strut test is valid for."""
    return CONCAVE_REACH * constants.c_D * constants.spacing


def strut_test(constants: StepConstants, envelope: Envelope, device):
    """(the strut test's tolerance per unit of l0, the ``wp.Mesh`` of the envelope's concave region): (-1, None)
    where no segment between two points inside can leave (a convex envelope, or no concave region)."""
    if constants.strut_tolerance < 0:
        return -1.0, None
    concave = envelope.concave_mesh(device, concave_reach(constants))
    return (-1.0, None) if concave is None else (constants.strut_tolerance, concave)


def force_scale(envelope: Envelope) -> float:
    """Fixed-point units per scene unit of the gather passes' force sums: 2^50 / (the bounding-box diagonal
    rounded up to a power of two). Sums up to 2^13 diagonals fit an int64, at a resolution of 2^-50 diagonals."""
    lo, hi = envelope.bounds
    diagonal = max(float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))), 1e-30)
    return float(2.0 ** (50 - math.ceil(math.log2(diagonal))))


def list_covers(valid, drift, s_last, s_prev, damping, threshold, list_threshold, skin):
    """Whether a Verlet list (built with ``skin`` at ``list_threshold``, ``valid``) still holds every pair within
    ``threshold`` this iteration: the last measured ``drift`` plus the most one iteration can add,
    (1 + damping) s_last + damping s_prev, twice, plus the threshold's growth, within the skin.

    Floats or (B,) arrays alike (the same float64 operations in the same order either way).
    """
    bound = drift + (1.0 + damping) * s_last + damping * s_prev
    return valid & (2.0 * bound + (threshold - list_threshold) <= skin)


REDUCE_THREADS = 65536
"""Threads of the grid-stride valence reduction (at most N)."""

QUEUE_MIN_NODES = 250_000
"""Nodes from which a CUDA Stepper queues its boundary response by default. On one H100 (bench/step.py,
settled cube) the queue cost 12 % at 1e4 nodes, tied at 1e5 and saved 14 % at 1e6 and 7 % at 1e7."""


def queue_by_default(device, nodes: int) -> bool:
    """Whether a Stepper on ``device`` (a ``wp.Device``) with ``nodes`` nodes queues its boundary response when
    not told: on CUDA from :data:`QUEUE_MIN_NODES` nodes; never on the CPU, whose one thread per node gains
    nothing from packing the queries together."""
    return bool(device.is_cuda) and nodes >= QUEUE_MIN_NODES


class SlotSorter:
    """Scratch arrays of a :class:`LatticeState`'s slot sort: keys from a cell-key kernel, a radix sort, the permute."""

    def __init__(self, state: LatticeState):
        d, n = state.device, state.n
        self.state = state
        self.keys = wp.zeros(2 * n, dtype=wp.int32, device=d)  # radix_sort_pairs needs twice the length
        self.order = wp.zeros(2 * n, dtype=wp.int32, device=d)
        self.arrays = {name: wp.zeros_like(getattr(state, name)) for name in PERMUTED}

    def sort(self, key_kernel, key_inputs: list) -> None:
        """Launch ``key_kernel(*key_inputs, keys, slots)``, then move every slot to its place in key order."""
        s, d, n = self.state, self.state.device, self.state.n
        wp.launch(key_kernel, n, inputs=key_inputs, outputs=[self.keys, self.order], device=d)
        wp.utils.radix_sort_pairs(self.keys, self.order, n)
        wp.launch(reorder.permute_nodes, n, inputs=[self.order, *(getattr(s, k) for k in PERMUTED)],
                  outputs=[self.arrays[k] for k in PERMUTED], device=d)
        for name in PERMUTED:
            wp.copy(getattr(s, name), self.arrays[name])


PERMUTED = ("x", "v", "t", "clearance", "ids", "reach", "concave_reach", "speed")
"""The per-slot arrays a slot sort moves (in ``reorder.permute_nodes``'s order)."""


def slot_grid_dims(extent: np.ndarray, cell: float, worlds: int = 1) -> list[int]:
    """Cells per axis of the sort keys at ``cell`` width, halved until ``worlds`` x cells fits an int32 key."""
    dims = [max(int(np.ceil(e / cell)), 1) for e in extent]
    while worlds * dims[0] * dims[1] * dims[2] >= 2**31 - 1:
        dims = [max(k // 2, 1) for k in dims]
    return dims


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
    have, drawn = 0, 0
    while have < n:
        if drawn > 1000 * (n + 16) / fill:
            raise EnvelopeError(f"envelope {envelope.source!r}: no point of the bounding box tests inside it "
                                f"({drawn} drawn, {have} inside)")
        batch = int(math.ceil((n - have) / fill * 1.2)) + 16
        pts = (lo + rng.random((batch, 3)) * (hi - lo)).astype(np.float32).astype(np.float64)
        drawn += batch
        inside = wp.zeros(batch, dtype=wp.int32, device=device)
        wp.launch(boundary.classify_inside, batch,
                  inputs=[mesh.id, wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device),
                          max_dist, FEATURE_EPS, winding_accuracy, sign_mode], outputs=[inside], device=device)
        keep = pts[inside.numpy().astype(bool)]
        out.append(keep)
        have += len(keep)
    return np.concatenate(out)[:n]
