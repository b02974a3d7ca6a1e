"""The fill probe's measures from its distances, on the host: the NumPy reference that ``kernels/nearest.py
probe_verdicts`` (the probe's verdict on the device) is tested against, and that is itself tested against
``analysis/fill.py fill_measurements``."""

import numpy as np

from warp_lattice.scene.envelope import Envelope


def probe_measures(d_surface: np.ndarray, d_interior: np.ndarray, top: float, s: float, envelope: Envelope,
                   params, radius: float = np.inf) -> dict | None:
    """The probe's measures (``coverage``, ``void``, ``top_gap``, as :func:`fill_measurements` gives them, in s)
    from the distances of a meter's surface and interior points to their nearest node, +inf where none lies within
    ``radius`` (scene units; at least ``params.coverage_radius`` s), and the highest node's z.

    The void is exact where its percentile's two order statistics lie within the radius, +inf where the lower one
    exceeds ``params.void_max`` s (it fails whatever the rest), and None where that cannot be told from distances
    within the radius (measure that lattice in full)."""
    if radius < params.coverage_radius * s:
        raise ValueError(f"a probe radius of {radius:g} misses coverage distances up to {params.coverage_radius * s:g}")
    out = {"available": True, "s": s, "coverage": float(np.mean(d_surface <= params.coverage_radius * s)),
           "top_gap": (float(envelope.bounds[1][2]) - top) / s}
    if not len(d_interior):
        out["void"] = 0.0
        return out
    with np.errstate(invalid="ignore"):  # (inf - inf where both order statistics are past the radius)
        void = float(np.percentile(d_interior, 99.0))
    if not np.isfinite(void):
        low = int(np.floor(0.99 * (len(d_interior) - 1)))
        lower, threshold = np.partition(d_interior, low)[low], params.void_max * s
        if lower <= threshold or radius < threshold:  # (past the radius, and the radius short of the threshold)
            return None
        void = np.inf
    out["void"] = void / s
    return out
