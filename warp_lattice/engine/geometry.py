"""What the stepper's kernels read of each world's envelope: its ``wp.Mesh``, the strut test's concave region, the
distances its mesh queries may reach and the fixed point's scale, as (B,) device rows (:class:`WorldGeometry`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_lattice.engine.iteration import concave_reach, force_scale, strut_test
from warp_lattice.engine.stepper_io import WorldSpec
from warp_lattice.errors import ParamError


@dataclass(frozen=True)
class WorldGeometry:
    """The envelopes of B worlds as the kernels take them (a mesh shared by worlds is built once)."""

    meshes: wp.array
    """(B,) uint64, each world's envelope ``wp.Mesh`` id."""
    concaves: wp.array
    """(B,) uint64, the ``wp.Mesh`` id of the envelope's concave region (0: no strut test)."""
    concave_max: wp.array
    """(B,) float32, the longest segment the concave region is valid for, scene units (-1: no strut test)."""
    strut_ratio: np.ndarray
    """(B,) float64, the strut test's tolerance per unit of l0 (-1: no test, a convex envelope)."""
    max_dist: wp.array
    """(B,) float32, the farthest a mesh query looks, scene units (4 bounding-box diagonals + 1)."""
    pad_tolerance: wp.array
    """(B,) float32, how far past the pad a node counts as on it, scene units (1e-6 diagonals)."""
    force_scale: wp.array
    """(B,) float64, fixed-point units per scene unit of the force sums (:func:`iteration.force_scale`)."""
    origin: np.ndarray
    """(3,) float64, the lowest corner of all worlds' bounding boxes, scene units."""
    extent: np.ndarray
    """(3,) float64, the size of the box over all worlds' bounding boxes, scene units."""
    bounds: np.ndarray
    """(B, 6) float64, each world's bounding box (lowest corner, highest corner), scene units."""
    winding_accuracy: float
    """The winding-number accuracy every world's inside test uses (shared by the batch)."""
    sign_mode: int
    """The inside test's mode (shared by the batch)."""
    keep: tuple
    """The ``wp.Mesh`` objects the ids above point into, kept alive."""

    @property
    def strut_tests(self) -> bool:
        """Whether some world has a strut test (a concave envelope)."""
        return bool((self.strut_ratio >= 0).any())

    @classmethod
    def of(cls, specs: Sequence[WorldSpec], device) -> WorldGeometry:
        """The rows of ``specs``' envelopes on ``device``; their inside tests must agree."""
        c = [s.constants for s in specs]
        if len({(k.winding_accuracy, k.sign_mode) for k in c}) > 1:
            raise ParamError("the worlds of a batch must share simulation.winding_accuracy and simulation.sign_mode")
        d = wp.get_device(device)
        tests = [strut_test(s.constants, s.envelope, d) for s in specs]
        concave = [m for _, m in tests]
        meshes: dict[int, wp.Mesh] = {}
        for s in specs:
            meshes.setdefault(id(s.envelope), s.envelope.warp_mesh(d))
        bounds = np.array([np.concatenate(s.envelope.bounds) for s in specs], dtype=np.float64)
        diag = np.linalg.norm(bounds[:, 3:] - bounds[:, :3], axis=1)
        origin = bounds[:, :3].min(axis=0)
        return cls(
            meshes=wp.array(np.array([meshes[id(s.envelope)].id for s in specs], dtype=np.uint64), dtype=wp.uint64,
                            device=d),
            concaves=wp.array(np.array([0 if m is None else m.id for m in concave], dtype=np.uint64),
                              dtype=wp.uint64, device=d),
            concave_max=wp.array(np.array([concave_reach(k) if m is not None else -1.0
                                           for k, m in zip(c, concave, strict=True)], np.float32),
                                 dtype=wp.float32, device=d),
            strut_ratio=np.array([ratio for ratio, _ in tests]),
            max_dist=wp.array((4.0 * diag + 1.0).astype(np.float32), dtype=wp.float32, device=d),
            pad_tolerance=wp.array((1e-6 * diag).astype(np.float32), dtype=wp.float32, device=d),
            force_scale=wp.array(np.array([force_scale(s.envelope) for s in specs]), dtype=wp.float64, device=d),
            origin=origin, extent=bounds[:, 3:].max(axis=0) - origin, bounds=bounds,
            winding_accuracy=c[0].winding_accuracy, sign_mode=c[0].sign_mode,
            keep=(tuple(meshes.values()), tuple(m for m in concave if m is not None)))
