"""A printable solid of a lattice: struts as cylinders, nodes as balls, one watertight, outward-wound body.

:func:`solidify` checks the options (:mod:`.options`), builds the solid by an exact boolean union (:mod:`.boolean`,
manifold3d) or by meshing its signed distance (:mod:`.sdf`, Warp), and checks the result as a manifold (one body,
its genus); :mod:`.writers` writes it as STL, OBJ, glTF binary or 3MF.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from warp_lattice.errors import RunFailure
from warp_lattice.lattice import Lattice
from warp_lattice.solid.options import SolidOptions, check_options

__all__ = ["Solid", "SolidOptions", "solidify"]


@dataclass(frozen=True)
class Solid:
    """A closed, oriented 2-manifold triangle mesh and how it was made.

    Attributes:
        vertices: (V, 3) float64, scene units.
        faces: (F, 3) int64, counter-clockwise seen from outside.
        method: ``boolean`` or ``sdf``.
        options: the checked options.
        volume: enclosed volume, scene units cubed.
        bodies: connected components (1 for a lattice that is one piece).
        genus: the surface's genus (the number of through-holes of the body).
        seconds: wall time of the geometry, writing excluded.
    """

    vertices: np.ndarray
    faces: np.ndarray
    method: str
    options: SolidOptions
    volume: float
    bodies: int
    genus: int
    seconds: float

    def summary(self) -> dict:
        return {"method": self.method, "triangles": int(len(self.faces)), "vertices": int(len(self.vertices)),
                "volume": self.volume, "bodies": self.bodies, "genus": self.genus, "seconds": round(self.seconds, 3),
                "strut_radius": self.options.strut_radius, "node_radius": self.options.ball_radius,
                "shell": self.options.shell, "clip": self.options.clip or self.options.shell is not None,
                **({"segments": self.options.segments} if self.method == "boolean" else
                   {"grid_step": self.options.grid_step})}


def solidify(lattice: Lattice, options: SolidOptions, device="cpu") -> Solid:
    """The solid of ``lattice`` (see :class:`SolidOptions`); a skin implies clipping to the envelope."""
    from warp_lattice.solid import boolean

    options = check_options(options, lattice)
    if options.shell is not None and not options.clip:
        options = SolidOptions(options.strut_radius, options.node_radius, options.shell, True, options.method,
                               options.segments, options.voxel)
    method = options.method
    start = time.perf_counter()
    if method == "boolean":
        solid = boolean.boolean_lattice(lattice, options)
        inner = None
        if options.shell is not None:
            from warp_lattice.solid.sdf import skin_inner_surface

            inner = skin_inner_surface(lattice.envelope, options.shell, options.grid_step, device)
        solid = boolean.finish_with_envelope(solid, lattice, options, inner)
    else:
        from warp_lattice.solid.sdf import sdf_lattice

        try:
            solid = boolean.to_manifold(*sdf_lattice(lattice, options, device))
        except Exception as exc:  # manifold3d's "not manifold" and the like: a fault of the mesher, not the input
            raise RunFailure(f"the signed-distance mesh is not a closed manifold ({exc}); try another --voxel or "
                             "--method boolean") from exc
    vertices, faces = boolean.from_manifold(solid)
    seconds = time.perf_counter() - start
    return Solid(vertices, faces, method, options, float(solid.volume()), len(solid.decompose()), int(solid.genus()),
                 seconds)
