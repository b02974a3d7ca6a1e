"""The compression: a flat pad along Z (the thesis's), or the envelope contracting towards its interior.

A pad pressing down to ``depth`` of the height acts sensibly where every solid part of a vertical line that
reaches above the pad's lowest height also reaches below it: the nodes it pushes then have room straight below.
Over a cavity, an arch or an overhang they do not (the roof's nodes would be pushed into the void), so
``mode = "auto"`` contracts the envelope there instead: every node is kept ``inset`` inside the surface, the inset
growing to the depth at which the contracted envelope holds ``depth`` of the volume, then shrinking back.

The controller moves one number, its ``pad``, from ``top`` to ``bottom`` and back (at the pad's speed);
:meth:`Press.heights` turns it into what the iteration uses: the pad's height and the inset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warp_lattice.scene.envelope import Envelope
from warp_lattice.scene.params import CompressionParams

MODES = ("auto", "pad", "contract")
COLUMNS = 64
"""Vertical lines per axis of the footprint the pad's test casts."""


@dataclass(frozen=True)
class Press:
    """How a run compresses its lattice."""

    mode: str
    """"pad" or "contract"."""
    reason: str
    """Why this mode (the scene's choice, or what ``auto`` found)."""
    top: float
    """The controller's pad at rest: the top of the envelope (pad), or the largest inset (contract)."""
    bottom: float
    """The controller's pad fully pressed: the pad's lowest height, or 0 (contract)."""
    ceiling: float
    """The top of the envelope along Z."""

    @property
    def inset_max(self) -> float:
        return self.top - self.bottom if self.mode == "contract" else 0.0

    def heights(self, pad: float) -> tuple[float, float]:
        """(the pad's height, the envelope's inset) for the controller's ``pad``."""
        if self.mode == "contract":
            return self.ceiling, max(self.top - pad, 0.0)
        return pad, 0.0

    def as_dict(self) -> dict:
        return {"mode": self.mode, "reason": self.reason, "inset_max": self.inset_max,
                "pad_bottom": self.bottom if self.mode == "pad" else None}


def overhang(envelope: Envelope, height: float, columns: int = COLUMNS, device="cpu") -> str:
    """Where a pad at ``height`` would push nodes with no room below them: "" when nowhere, else what was found.

    A convex envelope has no such place (its part below the pad is convex: the response's projections find it).
    Otherwise vertical lines on a grid over the footprint look for a solid part wholly above ``height`` that ends
    below on a ceiling (the face's outward normal has a Z component below -0.5): a cavity's roof, an arch, an overhang.
    """
    import warp as wp

    from warp_lattice.kernels import compression

    if envelope.convex:
        return ""
    lo, hi = envelope.bounds
    span = hi - lo
    u = (np.arange(columns) + 0.5) / columns
    gx, gy = np.meshgrid(lo[0] + u * span[0], lo[1] + u * span[1], indexing="ij")
    starts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, hi[2] + 0.01 * span[2] + 1e-9)])
    hits = 64
    length = float(1.02 * span[2] + 2e-9)
    heights = wp.zeros((len(starts), hits), dtype=wp.float32, device=device)
    normal_z = wp.zeros((len(starts), hits), dtype=wp.float32, device=device)
    count = wp.zeros(len(starts), dtype=wp.int32, device=device)
    wp.launch(compression.column_crossings, len(starts),
              inputs=[envelope.warp_mesh(device).id, wp.array(starts.astype(np.float32), dtype=wp.vec3, device=device),
                      length], outputs=[heights, normal_z, count], device=device)
    z, nz, n = heights.numpy(), normal_z.numpy(), count.numpy()
    eps = 1e-6 * float(span[2])
    for c in range(len(starts)):
        top = None
        for k in range(n[c]):
            if nz[c, k] > 0.0:
                top = float(z[c, k])
            elif top is not None:  # a solid part from top down to z[c, k]
                if z[c, k] > height - eps and nz[c, k] < -0.5:
                    return (f"a solid part of the vertical line at x = {starts[c, 0]:.4g}, y = {starts[c, 1]:.4g} "
                            f"spans z = {z[c, k]:.4g} to {top:.4g}, wholly above the pad's lowest height "
                            f"{height:.4g}, over a ceiling (a cavity, an arch or an overhang)")
                top = None
    return ""


def plan_press(envelope: Envelope, params: CompressionParams, interior_depths: np.ndarray | None = None,
               device="cpu") -> Press:
    """The :class:`Press` of a run: the scene's ``mode``, or for ``auto`` the pad unless :func:`overhang` finds a
    part it cannot press sensibly. ``interior_depths``: depths (> 0) of points uniform inside, for the inset."""
    lo, hi = envelope.bounds
    ceiling, floor = float(hi[2]), float(lo[2])
    pad_bottom = floor + params.depth * (ceiling - floor)
    mode, reason = params.mode, f"compression.mode = {params.mode!r}"
    if mode == "auto":
        found = overhang(envelope, pad_bottom, device=device)
        mode = "contract" if found else "pad"
        reason = f"auto: {found}" if found else "auto: every solid part of a vertical line reaching above the pad's " \
                                                 "lowest height reaches below it"
    if mode == "pad":
        return Press("pad", reason, ceiling, pad_bottom, ceiling)
    if interior_depths is None or len(interior_depths) == 0:
        from warp_lattice.analysis.fill import interior_samples

        interior_depths = -envelope.signed_distance(interior_samples(envelope, 8000, 1, device), device)
    inset = float(np.quantile(np.asarray(interior_depths), 1.0 - params.depth))
    return Press("contract", reason, inset, 0.0, ceiling)
