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
    """Checks a :class:`~warp_lattice.engine.state.LatticeState` against its envelope (scene units; L the scale; the
    escape tolerance is ``tolerance`` x max(L, the bounding box's diagonal))."""

    def __init__(self, state, envelope, L: float, winding_accuracy: float = 2.0,
                 tolerance: float = ESCAPE_TOLERANCE):
        self.state = state
        self.device = state.device
        self.mesh = envelope.warp_mesh(self.device)
        lo, hi = envelope.bounds
        diagonal = float(np.linalg.norm(hi - lo))
        self.max_dist = 4.0 * diagonal + 1.0
        self.tolerance = float(tolerance * max(L, diagonal))
        self.winding_accuracy = float(winding_accuracy)
        self.counts = InvariantCounts()
        d = self.device
        self._finite = wp.zeros(3, dtype=wp.int32, device=d)
        self._finite_init = wp.array(np.array([0, 0, INT32_MAX], np.int32), dtype=wp.int32, device=d)
        self._count = wp.zeros(1, dtype=wp.int32, device=d)
        self._excess = wp.zeros(1, dtype=wp.float32, device=d)
        self._first = wp.zeros(1, dtype=wp.int32, device=d)
        self._first_init = wp.array(np.array([INT32_MAX], np.int32), dtype=wp.int32, device=d)

    def finite(self) -> Violation | None:
        """A :class:`Violation` if any position or velocity is NaN or Inf."""
        s = self.state
        wp.copy(self._finite, self._finite_init)
        wp.launch(k.check_finite, s.n, inputs=[s.x, s.v, self._finite], device=self.device)
        bad_x, bad_v, first = (int(a) for a in self._finite.numpy())
        self.counts.checks += 1
        if bad_x == 0 and bad_v == 0:
            return None
        self.counts.non_finite += max(bad_x, bad_v)
        what = " and ".join(w for w, c in (("position", bad_x), ("velocity", bad_v)) if c)
        nodes = max(bad_x, bad_v)
        node = self._node(first)
        more = f" and {nodes - 1} more node{'s' * (nodes > 2)}" if nodes > 1 else ""
        return Violation("non_finite", nodes, node, f"non-finite {what} at node {node}{more}")

    def inside(self, pad_height: float) -> Violation | None:
        """A :class:`Violation` if a node lies outside the envelope, or above ``pad_height``, by more than the
        tolerance."""
        s = self.state
        self._count.zero_()
        self._excess.zero_()
        wp.copy(self._first, self._first_init)
        wp.launch(k.check_inside, s.n, inputs=[self.mesh.id, s.x, wp.vec3(0.0, 0.0, 1.0), float(pad_height),
                                               self.tolerance, self.max_dist, self.winding_accuracy, self._count,
                                               self._excess, self._first], device=self.device)
        count, excess, first = int(self._count.numpy()[0]), float(self._excess.numpy()[0]), int(self._first.numpy()[0])
        self.counts.inside_checks += 1
        if count == 0:
            return None
        self.counts.escaped += count
        self.counts.max_outside = max(self.counts.max_outside, excess)
        node = self._node(first)
        return Violation("escaped", count, node,
                         f"{count} node{'s' * (count > 1)} outside the envelope or above the pad (node {node}, by up "
                         f"to {excess:.3g}; tolerance {self.tolerance:.3g})", excess)

    def check(self, pad_height: float, inside: bool) -> Violation | None:
        """The finite check, then (if ``inside``) the inside check."""
        return self.finite() or (self.inside(pad_height) if inside else None)

    def springs(self, counted: int, written: int) -> bool:
        """Whether a snapshot's ``written`` springs are the ``counted`` ones of the iteration (never truncated)."""
        if counted != written:
            self.counts.truncated_snapshots += 1
            return False
        return True

    def _node(self, slot: int) -> int:
        ids = getattr(self.state, "ids", None)
        if ids is None or slot < 0 or slot >= self.state.n:
            return slot
        return int(ids.numpy()[slot])
