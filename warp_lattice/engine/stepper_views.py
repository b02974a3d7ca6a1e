"""The host's views of a stepper's worlds: their positions and springs now, copied back in node order (what a
snapshot, a sample, a watch and the fill probe's host fallback read), and their strut sums made on the device (a log
row, the probe's s)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from warp_lattice.analysis.basic import measures_of
from warp_lattice.engine.state import spring_pairs
from warp_lattice.kernels import measures, rows, springs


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
        count = self._write_springs(self._asked(worlds))
        return self._per_world(spring_pairs(self.state.edges.numpy()[:count], self.state.ids.numpy()))

    def _asked(self, worlds: Sequence[int] | None) -> wp.array:
        """The (B,) int32 device mask of the active worlds among ``worlds`` (None: all of them)."""
        if worlds is None or (self.b == 1 and 0 in worlds):
            return self.active
        want = np.zeros(self.b, dtype=np.int32)
        want[list(worlds)] = self._active[list(worlds)]
        self._want.assign(want)
        return self._want

    def _write_springs(self, mask: wp.array) -> int:
        """The springs of the worlds in ``mask`` into the spring buffer, grown until they fit; their count."""
        s = self.state
        while True:
            self._edge_count.zero_()
            wp.launch(springs.springs_from_candidates, s.n,
                      inputs=[s.t, s.candidates, s.candidate_count, self.start_dev, mask, self.wf, s.edges,
                              self._edge_count, int(self.geometry.strut_tests), s.cut],
                      device=self.device)
            count = int(self._edge_count.numpy()[0])
            if count <= s.edge_capacity:
                return count
            s.grow_edges(count)

    def _per_world(self, e: np.ndarray) -> list[np.ndarray]:
        """Sorted springs of all worlds in batch node indices, split into each world's own."""
        if self.b == 1:
            return [e]
        bounds = np.searchsorted(e[:, 0], self.start) if len(e) else np.zeros(self.b + 1, dtype=np.int64)
        return [(e[bounds[w]:bounds[w + 1]] - self.start[w]).astype(np.int32) for w in range(self.b)]

    def strut_measures(self, worlds: Sequence[int]) -> dict[int, dict]:
        """Per world of ``worlds`` (active ones), :func:`~warp_lattice.analysis.basic.basic_measurements` of its
        lattice now (the springs of :meth:`springs_now`, at :meth:`positions`), summed on the device
        (``kernels/measures.py``): the copies are three node-length arrays, not the lattice."""
        parts, mean = self._length_sums(worlds)
        s, m, d = self.state, self._measure, self.device
        m["mean"].assign(mean)
        wp.launch(measures.strut_sums, s.n, inputs=[*self._sums_inputs(worlds), m["mean"], 1, m["deviation_sum"],
                                                    m["valence"]], device=d)
        dev, valence = m["deviation_sum"].numpy(), m["valence"].numpy()
        unit = self._length_unit()
        return {w: measures_of(b - a, e, float(mean[w]), int(dev[a:b].sum()) * unit[w] / e if e else 0.0,
                               valence[a:b]) for w, (a, b, e) in parts.items()}

    def mean_lengths(self, worlds: Sequence[int]) -> dict[int, tuple[int, float]]:
        """Per world of ``worlds`` (active ones), (its springs now, their mean length): :meth:`strut_measures`'s
        first pass alone (what the fill probe measures in)."""
        parts, mean = self._length_sums(worlds)
        return {w: (e, float(mean[w])) for w, (_, _, e) in parts.items()}

    def _sums_inputs(self, worlds: Sequence[int]) -> list:
        s = self.state
        return [s.x, s.t, s.candidates, s.candidate_count, self.start_dev, self._asked(worlds), self.wf,
                int(self.geometry.strut_tests), s.cut]

    def _length_unit(self) -> np.ndarray:
        """(B,) float64: the length of one unit of a world's fixed-point sums."""
        return self.wf.numpy()[:, rows.WF_THRESHOLD].astype(np.float64) / measures.LENGTH_UNITS

    def _length_sums(self, worlds: Sequence[int]) -> tuple[dict[int, tuple[int, int, int]], np.ndarray]:
        """({world: (first slot, end slot, springs)}, (B,) float64 mean lengths) of the active worlds of ``worlds``;
        the valences stay in the scratch for the second pass."""
        s, m, d = self.state, self._measure_scratch(), self.device
        m["valence"].zero_()
        wp.launch(measures.strut_sums, s.n, inputs=[*self._sums_inputs(worlds), m["mean"], 0, m["length_sum"],
                                                    m["valence"]], device=d)
        sums, valence = m["length_sum"].numpy(), m["valence"].numpy()
        unit = self._length_unit()
        parts, mean = {}, np.zeros(self.b, dtype=np.float64)
        for w in (w for w in worlds if self._active[w]):
            a, b = int(self.start[w]), int(self.start[w + 1])
            e = int(valence[a:b].sum()) // 2
            mean[w] = int(sums[a:b].sum()) * unit[w] / e if e else 0.0
            parts[w] = (a, b, e)
        return parts, mean

    def keep(self, worlds: Sequence[int]) -> None:
        """A copy, on the device, of the lattices of ``worlds`` now (positions, slot order, springs), read back by
        :meth:`kept` (the last sample of a run whose samples stay on the device: a fault's outputs end with it)."""
        s = self.state
        count = self._write_springs(self._asked(worlds))
        k = getattr(self, "_kept", None)
        if k is None:
            k = self._kept = {"x": wp.empty_like(s.x), "ids": wp.empty_like(s.ids), "edges": None, "count": 0}
        if k["edges"] is None or k["edges"].shape[0] < count:
            k["edges"] = wp.empty(max(count, 1), dtype=wp.vec2i, device=self.device)
        wp.copy(k["x"], s.x)
        wp.copy(k["ids"], s.ids)
        if count:
            wp.copy(k["edges"], s.edges, count=count)
        k["count"], k["read"] = count, None

    def kept(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per world, the positions (float64, node order) and springs of the last :meth:`keep` (those of the worlds
        it kept; the others' springs are empty): read back once per keep (the worlds of a batch ask one by one)."""
        k = self._kept
        if k.get("read") is None:
            ids = k["ids"].numpy()
            x = np.empty((len(ids), 3), dtype=np.float64)
            x[ids] = k["x"].numpy()
            e = spring_pairs(k["edges"].numpy()[:k["count"]], ids)
            k["read"] = ([x[self.start[w]:self.start[w + 1]] for w in range(self.b)], self._per_world(e))
        xs, es = k["read"]
        return list(xs), list(es)

    def _measure_scratch(self) -> dict[str, wp.array]:
        """The per-slot sums of :meth:`strut_measures` (made at its first call: 20 bytes a node)."""
        if getattr(self, "_measure", None) is None:
            n, d = self.state.n, self.device
            self._measure = {"length_sum": wp.zeros(n, dtype=wp.int64, device=d),
                             "deviation_sum": wp.zeros(n, dtype=wp.int64, device=d),
                             "valence": wp.zeros(n, dtype=wp.int32, device=d),
                             "mean": wp.zeros(self.b, dtype=wp.float64, device=d)}
        return self._measure

    def springs_of_one(self) -> np.ndarray:
        """World 0's springs now (:meth:`springs_now` of a batch of one)."""
        return self.springs_now()[0]
