"""The host's views of a stepper's worlds: their positions and springs now, copied back in node order (what a
snapshot, a sample, the fill probe and a watch read)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from warp_lattice.kernels import springs


class HostViews:
    """The :class:`~warp_lattice.engine.stepper.Stepper`'s views on the host (its ``state``, ``start``, ``b``,
    ``active`` and scratch arrays)."""

    def positions(self) -> list[np.ndarray]:
        """Per world, (n_w, 3) float64 positions in node order."""
        x = self.state.positions()
        return [x[self.start[w]:self.start[w + 1]] for w in range(self.b)]

    def springs_now(self, worlds: Sequence[int] | None = None) -> list[np.ndarray]:
        """Per world, the (E_w, 2) int32 springs of the last iteration (from its temporary positions) in its node
        indices, sorted (empty for a finished world, and for one not in ``worlds`` where given: a probe or sample
        of a few worlds of a batch then reads and sorts only theirs). The spring buffer grows until every spring
        fits."""
        s, mask = self.state, self.active
        if worlds is not None and (self.b > 1 or 0 not in worlds):
            want = np.zeros(self.b, dtype=np.int32)
            want[list(worlds)] = self._active[list(worlds)]
            mask = self._want
            mask.assign(want)
        while True:
            self._edge_count.zero_()
            wp.launch(springs.springs_from_candidates, s.n,
                      inputs=[s.t, s.candidates, s.candidate_count, self.start_dev, mask, self.wf, s.edges,
                              self._edge_count, int(self.geometry.strut_tests), s.cut],
                      device=self.device)
            count = int(self._edge_count.numpy()[0])
            if count <= s.edge_capacity:
                break
            s.grow_edges(count)
        e = s.spring_pairs(count)
        if self.b == 1:
            return [e]
        bounds = np.searchsorted(e[:, 0], self.start) if len(e) else np.zeros(self.b + 1, dtype=np.int64)
        return [(e[bounds[w]:bounds[w + 1]] - self.start[w]).astype(np.int32) for w in range(self.b)]

    def springs_of_one(self) -> np.ndarray:
        """World 0's springs now (:meth:`springs_now` of a batch of one)."""
        return self.springs_now()[0]
