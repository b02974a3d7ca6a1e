"""What a solid lattice is made of, checked against the lattice before any geometry is built."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from warp_lattice.errors import SolidError
from warp_lattice.lattice import Lattice

METHODS = ("boolean", "sdf")
"""``boolean`` (the default) is the faster and the smaller on the CPU at every size measured (README, "Printable
solid"); ``sdf`` gives rounded joints (capsules) and meshes any field, at a mesh of many more triangles."""
DEFAULT_SEGMENTS = 16
"""Sides of a strut's prism (the ball has as many around its equator)."""
DEFAULT_VOXELS_PER_RADIUS = 3.0
"""The signed distance's grid step is the smallest radius over this (the thinnest strut spans 6 steps)."""
MAX_SDF_CELLS = 2**13
"""The most grid steps along the lattice's longest side: beyond it, ask for a coarser --voxel."""


@dataclass(frozen=True)
class SolidOptions:
    """A solid lattice's dimensions, in scene units.

    Attributes:
        strut_radius: every strut is a cylinder of this radius, from node centre to node centre.
        node_radius: every node is a ball of this radius (default: ``strut_radius``).
        shell: thickness of a skin on the envelope's inside joined to the lattice (None: no skin).
        clip: cut the lattice to the envelope.
        method: ``boolean`` (exact union of prisms and polyhedral balls, manifold3d) or ``sdf`` (marching cubes of
            the signed distance, Warp).
        segments: sides of a strut's prism (boolean), at least 3.
        voxel: the signed distance's grid step (sdf, and the skin's inner surface; default: the smallest radius
            over :data:`DEFAULT_VOXELS_PER_RADIUS`).
    """

    strut_radius: float
    node_radius: float | None = None
    shell: float | None = None
    clip: bool = False
    method: str = "boolean"
    segments: int = DEFAULT_SEGMENTS
    voxel: float | None = None

    @property
    def ball_radius(self) -> float:
        return self.strut_radius if self.node_radius is None else self.node_radius

    @property
    def grid_step(self) -> float:
        if self.voxel is not None:
            return self.voxel
        thinnest = min(self.strut_radius, self.ball_radius, self.shell or math.inf)
        return thinnest / DEFAULT_VOXELS_PER_RADIUS


def _positive(name: str, value, limit: float | None = None, what: str = "") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SolidError(f"{name} {value!r} is not a number") from None
    if not math.isfinite(v) or v <= 0:
        raise SolidError(f"{name} = {value:g} must be a positive length (scene units)")
    if limit is not None and v >= limit:
        raise SolidError(f"{name} = {v:g} is larger than the lattice: it must stay below {limit:.6g} ({what})")
    return v


def check_options(options: SolidOptions, lattice: Lattice) -> SolidOptions:
    """``options`` with every value checked against ``lattice``; one :class:`SolidError` line for the first wrong one.

    A radius must be positive, finite and below the diagonal of the lattice's bounding box; the skin's thickness
    below half the envelope's smallest extent; clipping and a skin need the envelope.
    """
    if options.method not in METHODS:
        raise SolidError(f"method {options.method!r} is not one of {', '.join(METHODS)}")
    if lattice.n_nodes == 0:
        raise SolidError("the lattice has no nodes: there is nothing to make solid")
    extent = np.ptp(lattice.positions, axis=0)
    diagonal = float(np.linalg.norm(extent))
    if diagonal <= 0:
        raise SolidError("the lattice's nodes are all at one point: there is nothing to make solid")
    bbox = "the diagonal of the lattice's bounding box"
    strut = _positive("--strut-radius", options.strut_radius, diagonal, bbox)
    node = None if options.node_radius is None else _positive("--node-radius", options.node_radius, diagonal, bbox)
    shell = None
    if options.shell is not None or options.clip:
        if lattice.envelope is None:
            flag = "--shell" if options.shell is not None else "--clip"
            raise SolidError(f"{flag} needs the envelope, and this lattice file holds none: give --envelope MESH "
                             "(or a scene name)")
        if options.shell is not None:
            env_extent = float(np.ptp(lattice.envelope.vertices, axis=0).min())
            shell = _positive("--shell", options.shell, env_extent / 2, "half the envelope's smallest extent")
    if isinstance(options.segments, bool) or not isinstance(options.segments, int) or options.segments < 3:
        raise SolidError(f"--segments {options.segments!r} must be a whole number of at least 3")
    voxel = None
    if options.voxel is not None:
        voxel = _positive("--voxel", options.voxel, diagonal, bbox)
    checked = SolidOptions(strut, node, shell, bool(options.clip), options.method, options.segments, voxel)
    if checked.method == "sdf" or shell is not None:
        span = float(max(extent.max(), np.ptp(lattice.envelope.vertices, axis=0).max() if shell else 0.0))
        cells = (span + 2 * max(strut, checked.ball_radius)) / checked.grid_step
        if cells > MAX_SDF_CELLS:
            raise SolidError(f"a grid step of {checked.grid_step:.4g} needs {cells:,.0f} steps along the lattice's "
                             f"longest side, more than {MAX_SDF_CELLS:,}: give a larger --voxel (at least "
                             f"{span / MAX_SDF_CELLS:.4g})")
    return checked
