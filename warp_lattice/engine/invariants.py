"""Runtime invariants of a run, checked on the device every few iterations (kernels in ``kernels/invariants.py``).

1. *Finite*: no NaN or Inf in any position or velocity (checked every ``check_every`` iterations,
   before every sample, state and checkpoint: one N-thread kernel and one small read-back).
2. *Inside*: every node within ``ESCAPE_TOLERANCE`` x max(L, diagonal) of the envelope (outside it
   by no more) and of the pad plane; the winding number decides the side (checked every ``inside_every``
   iterations and before every sample, state and checkpoint).
3. *Springs never truncated*: a snapshot's springs number what the iteration counted
   (:meth:`InvariantChecker.springs`; the spring buffer regrows on overflow, so this holds by
   construction and is counted, not assumed).

A failed check 1 or 2 stops the run: :func:`~warp_lattice.engine.simulate.simulate` keeps the last good
sample as the final state, does not overwrite the last good checkpoint, and raises
:class:`~warp_lattice.errors.InvariantError` saying what, where and when.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_lattice.kernels import invariants as k

ESCAPE_TOLERANCE = 1e-5
"""A node may lie outside the envelope (or above the pad) by this fraction of max(L, bounding-box diagonal): 0.017 in
the 1000-cube. Ten times the boundary kernel's own pad tolerance (1e-6 diagonal, where its alternating projections
stop), about 100 times float32 rounding at the surface. Soak runs of the built-in scenes with no tolerance at all saw
nodes at most 2.5e-6 L outside (the tetrahedron, at the pad), 1e-7 to 2.4e-7 L elsewhere."""
INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class Violation:
    """A failed invariant."""

    kind: str
    """non_finite | escaped"""
    nodes: int
    """Nodes at fault."""
    first: int
    """The smallest node index at fault (slot order mapped to node order where the state has ``ids``)."""
    detail: str
    """One phrase: what was found."""
    excess: float = 0.0
    """escaped: the largest distance outside, scene units."""


@dataclass
class InvariantCounts:
    """Running totals, for the report and the soak script."""

    checks: int = 0
    inside_checks: int = 0
    non_finite: int = 0
    escaped: int = 0
    max_outside: float = 0.0
    """Largest distance outside the envelope or above the pad of any node at fault, scene units."""
    truncated_snapshots: int = 0

    def as_dict(self) -> dict:
        return {"checks": self.checks, "inside_checks": self.inside_checks, "non_finite": self.non_finite,
                "escaped": self.escaped, "max_outside": self.max_outside,
                "truncated_snapshots": self.truncated_snapshots}


class InvariantChecker:
    """Checks the worlds of a :class:`~warp_lattice.engine.state.LatticeState` against their envelopes.

    ``envelopes`` and ``L`` (the scale): one for a state of one world, or one per world, whose slots are
    ``start[w]:start[w + 1]`` (default: one world of every slot). World w's escape tolerance is ``tolerance`` x
    max(L_w, its bounding box's diagonal), scene units. ``finite`` and ``inside`` check one world; ``check_worlds``
    checks several with one launch of each kernel.
    """

    def __init__(self, state, envelopes, L, winding_accuracy: float = 2.0, tolerance: float = ESCAPE_TOLERANCE,
                 start=None):
        self.state = state
        self.device = d = state.device
        envs = list(envelopes) if isinstance(envelopes, (list, tuple)) else [envelopes]
        b = self.b = len(envs)
        scales = np.broadcast_to(np.asarray(L, dtype=np.float64), (b,))
        self.start = np.asarray([0, state.n] if start is None else start, dtype=np.int64)
        if len(self.start) != b + 1:
            raise ValueError(f"{b} envelopes need {b + 1} slot offsets, got {len(self.start)}")
        meshes: dict[int, object] = {}
        for e in envs:
            meshes.setdefault(id(e), e.warp_mesh(d))
        self._meshes = meshes  # kept alive: the ids below point into them
        diagonal = np.array([float(np.linalg.norm(e.bounds[1] - e.bounds[0])) for e in envs])
        self.max_dists = 4.0 * diagonal + 1.0
        """Per world, the queries' reach, scene units."""
        self.tolerances = tolerance * np.maximum(scales, diagonal)
        """Per world, how far a node may lie outside, scene units."""
        self.winding_accuracy = float(winding_accuracy)
        self.world_counts = [InvariantCounts() for _ in range(b)]
        self._start = wp.array(self.start.astype(np.int32), dtype=wp.int32, device=d)
        self._mesh_ids = wp.array(np.array([meshes[id(e)].id for e in envs], dtype=np.uint64), dtype=wp.uint64,
                                  device=d)
        self._max_dist = wp.array(self.max_dists.astype(np.float32), dtype=wp.float32, device=d)
        self._tolerance = wp.array(self.tolerances.astype(np.float32), dtype=wp.float32, device=d)
        init = np.tile(np.array([0, 0, INT32_MAX], np.int32), (b, 1))
        self._finite = wp.zeros((b, 3), dtype=wp.int32, device=d)
        self._finite_init = wp.array(init, dtype=wp.int32, device=d)
        self._count = wp.zeros(b, dtype=wp.int32, device=d)
        self._excess = wp.zeros(b, dtype=wp.float32, device=d)
        self._first = wp.zeros(b, dtype=wp.int32, device=d)
        self._first_init = wp.array(np.full(b, INT32_MAX, np.int32), dtype=wp.int32, device=d)
        self._want = wp.zeros(b, dtype=wp.int32, device=d)
        self._pad = wp.zeros(b, dtype=wp.float32, device=d)

    @property
    def counts(self) -> InvariantCounts:
        """World 0's running totals (the run's, for one world)."""
        return self.world_counts[0]

    @property
    def max_dist(self) -> float:
        return float(self.max_dists[0])

    @property
    def tolerance(self) -> float:
        return float(self.tolerances[0])

    def finite_worlds(self, worlds) -> dict[int, Violation]:
        """The :class:`Violation` of each of ``worlds`` with a NaN or Inf position or velocity (one launch)."""
        s = self.state
        wp.copy(self._finite, self._finite_init)
        wp.launch(k.check_finite, s.n, inputs=[s.x, s.v, self._start, self._finite], device=self.device)
        rows = self._finite.numpy()
        out = {}
        for w in worlds:
            bad_x, bad_v, first = (int(a) for a in rows[w])
            c = self.world_counts[w]
            c.checks += 1
            if bad_x == 0 and bad_v == 0:
                continue
            nodes = max(bad_x, bad_v)
            c.non_finite += nodes
            what = " and ".join(name for name, n in (("position", bad_x), ("velocity", bad_v)) if n)
            node = self._node(w, first)
            more = f" and {nodes - 1} more node{'s' * (nodes > 2)}" if nodes > 1 else ""
            out[w] = Violation("non_finite", nodes, node, f"non-finite {what} at node {node}{more}")
        return out

    def inside_worlds(self, worlds, pad_heights) -> dict[int, Violation]:
        """The :class:`Violation` of each of ``worlds`` with a node outside its envelope, or above its pad
        (``pad_heights``, one per world of the state), by more than its tolerance (one launch)."""
        s, b = self.state, self.b
        want = np.zeros(b, dtype=np.int32)
        want[list(worlds)] = 1
        self._want.assign(want)
        self._pad.assign(np.broadcast_to(np.asarray(pad_heights, dtype=np.float32), (b,)))
        self._count.zero_()
        self._excess.zero_()
        wp.copy(self._first, self._first_init)
        wp.launch(k.check_inside, s.n, inputs=[self._mesh_ids, s.x, self._start, self._want, wp.vec3(0.0, 0.0, 1.0),
                                               self._pad, self._tolerance, self._max_dist, self.winding_accuracy,
                                               self._count, self._excess, self._first], device=self.device)
        count, excess, first = self._count.numpy(), self._excess.numpy(), self._first.numpy()
        out = {}
        for w in worlds:
            c = self.world_counts[w]
            c.inside_checks += 1
            if count[w] == 0:
                continue
            n, far = int(count[w]), float(excess[w])
            c.escaped += n
            c.max_outside = max(c.max_outside, far)
            node = self._node(w, int(first[w]))
            out[w] = Violation("escaped", n, node,
                               f"{n} node{'s' * (n > 1)} outside the envelope or above the pad (node {node}, by up "
                               f"to {far:.3g}; tolerance {self.tolerances[w]:.3g})", far)
        return out

    def check_worlds(self, finite, inside, pad_heights) -> dict[int, Violation]:
        """The finite check of the worlds ``finite``, then the inside check of those of ``inside`` that passed it."""
        bad = self.finite_worlds(finite) if len(finite) else {}
        rest = [w for w in inside if w not in bad]
        if rest:
            bad.update(self.inside_worlds(rest, pad_heights))
        return bad

    def finite(self) -> Violation | None:
        """A :class:`Violation` if a position or velocity of world 0 is NaN or Inf."""
        return self.finite_worlds([0]).get(0)

    def inside(self, pad_height: float) -> Violation | None:
        """A :class:`Violation` if a node of world 0 lies outside the envelope, or above ``pad_height``, by more
        than the tolerance."""
        return self.inside_worlds([0], np.full(self.b, pad_height)).get(0)

    def check(self, pad_height: float, inside: bool) -> Violation | None:
        """The finite check, then (if ``inside``) the inside check, of world 0."""
        return self.finite() or (self.inside(pad_height) if inside else None)

    def springs(self, counted: int, written: int, world: int = 0) -> bool:
        """Whether a snapshot's ``written`` springs are the ``counted`` ones of the iteration (never truncated)."""
        if counted != written:
            self.world_counts[world].truncated_snapshots += 1
            return False
        return True

    def _node(self, w: int, slot: int) -> int:
        """World w's node index of a slot (slot order mapped to node order where the state has ``ids``)."""
        ids = getattr(self.state, "ids", None)
        if slot < 0 or slot >= self.state.n:
            return slot
        node = slot if ids is None else int(ids.numpy()[slot])
        return node - int(self.start[w])
