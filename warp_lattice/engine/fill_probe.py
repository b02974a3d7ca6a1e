"""The controllers' fill probe on the device: whether a world's lattice now covers its envelope's surface, leaves no
void and reaches the top (:func:`~warp_lattice.analysis.fill.fill_verdict` of those three measures), without
reading its lattice back.

Per probe: the worlds' mean strut lengths s (:meth:`HostViews.mean_lengths`: fixed-point sums, within about 1e-12 of
the host's float64 mean, so a verdict could differ from the host's only at a tie with a threshold), a cell grid of
the positions, and for each asked world the distance from its meter's sample points to the nearest node within a
radius R (``kernels/nearest.py``), and its highest node. The host reads 12,000 distances a world (the default
samples) instead of its positions and springs. R is ``RADIUS_FACTOR`` times the larger of the coverage radius and
the void threshold: every coverage distance and the void's percentile are exact where they are below R (as the
host's k-d tree gives them), and a percentile that needs a distance past R while it could still pass is measured on
the host (:meth:`FillMeter.fills`; counted in ``host_fallbacks``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from warp_lattice.analysis.fill import FillMeter, fill_verdict, length_scale, probe_measures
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

    def fills(self, worlds: Sequence[int]) -> list[bool]:
        """For each of ``worlds`` (in order), whether its lattice now fills its envelope: the verdict of
        :meth:`FillMeter.fills` on it."""
        st = self.stepper
        lengths = st.mean_lengths(worlds)
        s = {}
        for w in worlds:
            e, mean = lengths.get(w, (0, 0.0))
            s[w] = length_scale(e, mean, int(st.start[w + 1] - st.start[w]), self.envelopes[w])
        answers = []
        for w, (d_surface, d_interior, top, radius) in self.distances(worlds, s).items():
            meter = self.meters[w]
            m = probe_measures(d_surface, d_interior, top, s[w], self.envelopes[w], meter.params, radius)
            if m is None:  # the void's percentile needs a distance past R: the host's k-d tree
                self.host_fallbacks += 1
                answers.append(meter.fills(st.positions()[w], st.springs_now([w])[w]))
            else:
                answers.append(not fill_verdict(m, meter.params))
        return answers

    def distances(self, worlds: Sequence[int], s: dict[int, float]) -> dict[int, tuple]:
        """Per world of ``worlds`` (in order), with its lattice now and s[w] its mean strut length: (the float64
        distances of its meter's surface points to their nearest node, those of its interior points, +inf past R;
        its highest node's z; R)."""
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
        outs = []
        for k, w in enumerate(worlds):
            pts = self._samples_of(self.meters[w])
            out = wp.empty(pts.shape[0], dtype=wp.float64, device=self.device)
            wp.launch(nearest.nearest_node, pts.shape[0],
                      inputs=[pts, w, float(radius[w]), st.state.x, grid.geom, grid.cell_dims, grid.cell_start,
                              grid.cell_end, grid.order, out], device=self.device)
            first, end = int(st.start[w]), int(st.start[w + 1])
            wp.launch(nearest.highest_node, end - first, inputs=[st.state.x, first, top[k:k + 1]], device=self.device)
            outs.append(out)
        tops = top.numpy().astype(np.float64)
        result = {}
        for k, w in enumerate(worlds):
            d = outs[k].numpy()
            d[d > radius[w]] = np.inf
            surface = len(self.meters[w].samples.surface)
            result[w] = (d[:surface], d[surface:], float(tops[k]), float(radius[w]))
        return result
