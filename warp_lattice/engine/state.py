"""Device state of the nodes of 1..B lattices: positions, velocities, springs. Allocation and regrowth."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from warp_lattice.errors import CapacityError
from warp_lattice.scene.validate import check_node_count

INT32_MAX = 2**31 - 1


MOTION_SLOTS = 1024
"""Most partial slots of a world's per-iteration speed and drift maxima (see ``kernels.integrate.move_and_damp``)."""
class LatticeState:
    """Per-node and per-spring arrays on one Warp device. Lengths in scene units.

    Attributes:
        x: (N,) vec3f, positions.
        v: (N,) vec3f, velocities, scene units per iteration (a force is a displacement, added to v).
        t: (N,) vec3f, temporary positions x + v of the current iteration.
        valence: (N,) int32, springs per node of the current iteration.
        clearance: (N,) float32, lower bound of each node's distance to the envelope surface.
        reach: (N,) float32, lower bound of the distance of each temporary position t to the surface (the strut
            test's, see ``kernels.struts.strut_reach``; set each iteration where the envelope is not convex).
        concave_reach: (N,) float32, lower bound of the distance of each t to the envelope's concave region
            (carried between iterations, less the drift of t).
        speed: (N,) float32, |t - x| of each node this iteration (the strut test's).
        edges: (C,) vec2i, the spring buffer, filled for snapshots (``Stepper.springs_now``), grown until all fit.
        t_build: (N,) vec3f, the temporary positions the candidate list was built on.
        ids: (N,) int32, the node (its index in the input order) held in each slot; slots are reordered
            by hash cell for memory locality, every host view (positions, springs) is in node order.
        candidates: (S, N) int32, the Verlet candidate list, candidate c of slot i at [c, i] (2-d: its offsets are
            64-bit, so S x N may pass 2^31 entries).
        candidate_count: (N,) int32, candidates per node (counts past S).
        candidate_overflow: (1,) int32, the largest count above S of the last build.
        cut: (S, N) int8, the strut test's answer per candidate pair within D, this iteration's: the part of its
            spring's pull taken away, 0 (a whole spring) to 100 (no spring: the segment leaves the envelope;
            ``kernels/rows.py`` CUT_NONE, CUT_ALL); (1, 1) unless the envelope needs the test (``needs_cut``).
    """

    def __init__(self, positions: np.ndarray, device, edge_capacity: int):
        n = len(positions)
        check_node_count(n)
        self.device = wp.get_device(device)
        self.n = n
        self.x = wp.array(np.asarray(positions, dtype=np.float32), dtype=wp.vec3, device=device)
        self.v = wp.zeros(n, dtype=wp.vec3, device=device)
        self.t = wp.zeros(n, dtype=wp.vec3, device=device)
        self.valence = wp.zeros(n, dtype=wp.int32, device=device)
        self.clearance = wp.zeros(n, dtype=wp.float32, device=device)
        self.reach = wp.zeros(n, dtype=wp.float32, device=device)
        self.concave_reach = wp.zeros(n, dtype=wp.float32, device=device)
        self.speed = wp.zeros(n, dtype=wp.float32, device=device)
        self.edges = wp.zeros(max(int(edge_capacity), 1), dtype=wp.vec2i, device=device)
        self.t_build = wp.zeros(n, dtype=wp.vec3, device=self.device)
        self.regrowths = 0
        self.ids = wp.array(np.arange(n, dtype=np.int32), dtype=wp.int32, device=self.device)
        self.candidate_slots = 0
        self.candidates = wp.zeros((1, 1), dtype=wp.int32, device=self.device)
        self.candidate_count = wp.zeros(n, dtype=wp.int32, device=self.device)
        self.candidate_overflow = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.needs_cut = False
        self.cut = wp.zeros((1, 1), dtype=wp.int8, device=self.device)

    @property
    def edge_capacity(self) -> int:
        return self.edges.shape[0]

    def grow_edges(self, needed: int) -> None:
        """Reallocate the spring buffer for at least ``needed`` springs (25% headroom)."""
        capacity = min(int(math.ceil(needed * 1.25)) + 16, INT32_MAX)
        if capacity < needed:
            raise CapacityError(f"spring buffer overflow: {needed} springs exceed the int32 index range")
        try:
            self.edges = wp.zeros(capacity, dtype=wp.vec2i, device=self.device)
        except Exception as exc:
            raise CapacityError(f"spring buffer cannot grow to {capacity} springs on {self.device}: {exc}") from None
        self.regrowths += 1

    def grow_candidates(self, slots: int) -> None:
        """Reallocate the candidate list for ``slots`` candidates per node."""
        # Warp keeps an array's byte strides as int32: a row (N int32) must stay < 2 GiB (true under MAX_NODES;
        # kept so the limit is stated where the layout is)
        if 4 * self.n > INT32_MAX:
            raise CapacityError(f"candidate list overflow: a row of {self.n} nodes exceeds Warp's 2 GiB stride")
        try:
            self.candidates = wp.zeros((slots, self.n), dtype=wp.int32, device=self.device)
            if self.needs_cut:
                self.cut = wp.zeros((slots, self.n), dtype=wp.int8, device=self.device)
        except Exception as exc:
            raise CapacityError(f"candidate list cannot grow to {slots} per node on {self.device}: {exc}") from None
        self.candidate_slots = slots

    def node_order(self, per_slot: np.ndarray) -> np.ndarray:
        """A per-slot host array put in node order."""
        out = np.empty_like(per_slot)
        out[self.ids.numpy()] = per_slot
        return out

    def positions(self) -> np.ndarray:
        """(N, 3) float64 copy of x, in node order."""
        return self.node_order(self.x.numpy().astype(np.float64))

    def positions32(self) -> np.ndarray:
        """(N, 3) float32 copy of x, in node order (what a view draws: half the copy of :meth:`positions`)."""
        return self.node_order(self.x.numpy())

    def velocities(self) -> np.ndarray:
        """(N, 3) float64 copy of v, in node order."""
        return self.node_order(self.v.numpy().astype(np.float64))

    def valences(self) -> np.ndarray:
        """(N,) int32 copy of the valences of the last iteration, in node order."""
        return self.node_order(self.valence.numpy())

    def spring_pairs(self, count: int) -> np.ndarray:
        """(E, 2) int32 copy of the springs among the first ``count`` buffer entries (contacts, the entries
        (i, -1 - j), left out), in node indices, i < j, sorted by (i, j)."""
        return spring_pairs(self.edges.numpy()[:count], self.ids.numpy())


def spring_pairs(entries: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(E, 2) int32 springs in node indices, i < j, sorted by (i, j), of spring buffer entries (C, 2) in slot
    indices (entries (i, -1 - j), contacts, left out) and the (N,) node of each slot."""
    raw = entries.reshape(-1, 2)
    e = ids[raw[raw[:, 1] >= 0]]
    if not len(e):
        return np.zeros((0, 2), dtype=np.int32)
    n = len(ids)
    a, b = e[:, 0].astype(np.int64), e[:, 1].astype(np.int64)
    key = np.minimum(a, b) * n + np.maximum(a, b)  # (i, j) order is key order: one sort (a lexsort's
    key.sort()  # two passes took 2.3 s of 2.6 for 5e6 springs)
    out = np.empty((len(key), 2), dtype=np.int32)
    out[:, 0], out[:, 1] = np.divmod(key, n)
    return out
