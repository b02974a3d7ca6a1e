"""The controllers' fill probe on the device: whether a world's lattice now covers its envelope's surface, leaves no
void and reaches the top (:func:`~warp_lattice.analysis.fill.fill_verdict` of those three measures), without
reading its lattice back.

Per probe: the worlds' mean strut lengths s (:meth:`HostViews.mean_lengths`: fixed-point sums, within about 1e-12 of
the host's float64 mean, so a verdict could differ from the host's only at a tie with a threshold), a cell grid of
the positions, and for each asked world the distance from its meter's sample points to the nearest node within a
radius R (``kernels/nearest.py``), and its highest node; then the verdict, on the device too
(``probe_verdicts``: the host's measures and ``fill_verdict`` replayed), so the host reads one number a
world, not its 12,000 distances (the default samples) nor its positions and springs. R is ``RADIUS_FACTOR`` times
the larger of the coverage radius and the void threshold: every coverage distance and the void's percentile are
exact where they are below R (as the host's k-d tree gives them), and a percentile that needs a distance past R
while it could still pass is measured on the host (:meth:`FillMeter.fills`; counted in ``host_fallbacks``). A
report state's measures take the distances themselves (:meth:`FillProbe.distances`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from warp_lattice.analysis.fill import FillMeter, length_scale
from warp_lattice.engine.neighbours import CellGrid
from warp_lattice.kernels import nearest

RADIUS_FACTOR = 1.5
"""R in units of the larger of ``fill.coverage_radius`` and ``fill.void_max``."""


class FillProbe:
    """The fill probe of a stepper's worlds, each with its :class:`FillMeter` (``meters``: one per world, shared
    where the envelope and ``[fill]`` are).

    ``host_fallbacks``: probes whose void needed the host (a count)."""

    def __init__(self, stepper, meters: Sequence[FillMeter], envelopes: Sequence):
        self.stepper, self.meters, self.envelopes = stepper, list(meters), list(envelopes)
        self.device = stepper.device
        self._points: dict[int, wp.array] = {}
        self._grid: CellGrid | None = None
        """The cell grid of the positions, laid out anew at each probe's radii (its arrays kept)."""
        self._per_world: tuple | None = None
        self._bounds = np.array([np.concatenate(e.bounds) for e in envelopes], dtype=np.float64).reshape(-1, 6)
        self.host_fallbacks = 0

    def _samples_of(self, meter: FillMeter) -> wp.array:
        """The meter's surface and interior points, on the device (once per meter)."""
        key = id(meter)
        if key not in self._points:
            sm = meter.samples
            self._points[key] = wp.array(np.concatenate([sm.surface, sm.interior]), dtype=wp.vec3d,
                                         device=self.device)
        return self._points[key]

    def _static(self) -> tuple[wp.array, wp.array, wp.array]:
        """Per world, on the device (once): its meter's surface and interior point counts, and its limits
        (``kernels/nearest.py`` FL_* columns)."""
        if self._per_world is None:
            b = len(self.meters)
            limits = np.zeros((b, nearest.FL_COLUMNS))
            for w, (m, e) in enumerate(zip(self.meters, self.envelopes, strict=True)):
                p = m.params
                limits[w, [nearest.FL_TOP, nearest.FL_COVERAGE_RADIUS, nearest.FL_COVERAGE_MIN, nearest.FL_VOID_MAX,
                           nearest.FL_TOP_GAP_MAX]] = (float(e.bounds[1][2]), p.coverage_radius, p.coverage_min,
                                                       p.void_max, p.top_gap_max)
            counts = np.array([(len(m.samples.surface), len(m.samples.interior)) for m in self.meters], dtype=np.int32)
            self._per_world = (wp.array(counts[:, 0], dtype=wp.int32, device=self.device),
                               wp.array(counts[:, 1], dtype=wp.int32, device=self.device),
                               wp.array(limits, dtype=wp.float64, device=self.device))
        return self._per_world

    def fills(self, worlds: Sequence[int]) -> list[bool]:
        """For each of ``worlds`` (in order), whether its lattice now fills its envelope: the verdict of
        :meth:`FillMeter.fills` on it, decided on the device (``kernels/nearest.probe_verdicts``; the host reads one
        number a world), and on the host where the void needs a distance past R."""
        if not worlds:
            return []
        st = self.stepper
        s = self.lengths(worlds)
        d, first, top, radius = self._launch(worlds, s)
        asked = wp.array(np.column_stack([np.asarray(worlds), first]).astype(np.int32), dtype=wp.int32,
                         device=self.device)
        sr = wp.array(np.column_stack([[s[w] for w in worlds], [radius[w] for w in worlds]]), dtype=wp.float64,
                      device=self.device)
        surface, interior, limits = self._static()
        verdict = wp.empty(len(worlds), dtype=wp.int32, device=self.device)
        wp.launch(nearest.probe_verdicts, len(worlds), inputs=[d, asked, sr, surface, interior, limits, top, verdict],
                  device=self.device)
        answers = []
        for w, v in zip(worlds, verdict.numpy().tolist(), strict=True):
            if v == nearest.ASK_HOST:  # the void's percentile needs a distance past R: the host's k-d tree
                self.host_fallbacks += 1
                answers.append(self.meters[w].fills(st.positions()[w], st.springs_now([w])[w]))
            else:
                answers.append(v == nearest.FILLS)
        return answers

    def lengths(self, worlds: Sequence[int]) -> dict[int, float]:
        """s of each of ``worlds`` now: its mean strut length from the device's sums, else its node spacing."""
        st = self.stepper
        lengths = st.mean_lengths(worlds)
        out = {}
        for w in worlds:
            e, mean = lengths.get(w, (0, 0.0))
            out[w] = length_scale(e, mean, int(st.start[w + 1] - st.start[w]), self.envelopes[w])
        return out

    def _launch(self, worlds: Sequence[int], s: dict[int, float]):
        """The distances of ``worlds``' sample points to their nearest node within R, on the device, one world
        after another (surface points, then interior ones); (the distances, each world's first index into them,
        the highest node of each, R of every world (B,), 0 where not asked). No synchronisation."""
        st = self.stepper
        radius = np.zeros(st.b)
        for w in worlds:
            p = self.meters[w].params
            radius[w] = RADIUS_FACTOR * max(p.coverage_radius, p.void_max) * s[w]
        extent = np.maximum(self._bounds[:, 3:] - self._bounds[:, :3], 1e-300).max(axis=1)
        widths = np.where(radius > 0.0, radius, extent)  # (the worlds not asked: one cell each)
        if self._grid is None:
            self._grid = CellGrid(st.state.n, self._bounds, widths, self.device)
        else:
            self._grid.layout(widths)
        grid = self._grid
        grid.build(st.state.x, st.start_dev)
        top = wp.empty(len(worlds), dtype=wp.float32, device=self.device)
        top.fill_(-np.inf)
        pts = [self._samples_of(self.meters[w]) for w in worlds]
        first = np.concatenate([[0], np.cumsum([p.shape[0] for p in pts])]).astype(np.int64)
        d = wp.empty(max(int(first[-1]), 1), dtype=wp.float64, device=self.device)
        for k, w in enumerate(worlds):
            n = pts[k].shape[0]
            wp.launch(nearest.nearest_node, n,
                      inputs=[pts[k], w, float(radius[w]), st.state.x, grid.geom, grid.cell_dims, grid.cell_start,
                              grid.cell_end, grid.order, d[int(first[k]):int(first[k]) + n]], device=self.device)
            a, b = int(st.start[w]), int(st.start[w + 1])
            wp.launch(nearest.highest_node, b - a, inputs=[st.state.x, a, top[k:k + 1]], device=self.device)
        return d, first[:-1], top, radius

    def distances(self, worlds: Sequence[int], s: dict[int, float]) -> dict[int, tuple]:
        """Per world of ``worlds`` (in order), with its lattice now and s[w] its mean strut length: (the float64
        distances of its meter's surface points to their nearest node, those of its interior points, +inf past R;
        its highest node's z; R)."""
        d_dev, first, top, radius = self._launch(worlds, s)
        tops, d_all = top.numpy().astype(np.float64), d_dev.numpy()
        result = {}
        for k, w in enumerate(worlds):
            surface, n = len(self.meters[w].samples.surface), self._samples_of(self.meters[w]).shape[0]
            d = d_all[int(first[k]):int(first[k]) + n].copy()
            d[d > radius[w]] = np.inf
            result[w] = (d[:surface], d[surface:], float(tops[k]), float(radius[w]))
        return result
