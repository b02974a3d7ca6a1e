"""The solid lattice as an exact boolean union of prisms (struts) and polyhedral balls (nodes), by manifold3d.

Each prism's polygon and each ball's polyhedron is scaled to the area (volume) of the circle (ball) it stands for,
so the solid's volume is the ideal primitives' to within what the facets change in their overlaps.
"""

from __future__ import annotations

import math

import numpy as np

from warp_lattice.errors import RunFailure
from warp_lattice.lattice import Lattice
from warp_lattice.solid.options import SolidOptions


def _manifold():
    import manifold3d

    return manifold3d


def to_manifold(vertices: np.ndarray, faces: np.ndarray):
    """A ``manifold3d.Manifold`` of a closed, oriented triangle mesh (float64 vertices)."""
    mf = _manifold()
    mesh = mf.Mesh64(np.ascontiguousarray(vertices, dtype=np.float64),
                     np.ascontiguousarray(faces, dtype=np.uint64))
    return mf.Manifold(mesh)


def from_manifold(solid) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, faces (F, 3) int64) of a Manifold."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts).astype(np.int64)


def strut_prisms(lattice: Lattice, radius: float, segments: int) -> list:
    """One prism per strut of non-zero length, from node centre to node centre, of the circle's area."""
    mf = _manifold()
    scale = math.sqrt(2 * math.pi / (segments * math.sin(2 * math.pi / segments)))
    unit = mf.Manifold.cylinder(1.0, radius * scale, radius * scale, segments)
    p = lattice.positions
    a, b = p[lattice.edges[:, 0]], p[lattice.edges[:, 1]]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = length > 1e-12 * max(float(np.abs(p).max()), 1.0)
    z = d[ok] / length[ok, None]
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = np.cross(z, helper)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    frames = np.stack([x, y, z * length[ok, None], a[ok]], axis=2)  # (E, 3, 4): columns x, y, axis, origin
    return [unit.transform(m) for m in frames]


def node_balls(lattice: Lattice, radius: float, segments: int) -> list:
    """One polyhedral ball per node, of the ball's volume."""
    mf = _manifold()
    ball = mf.Manifold.sphere(radius, segments)
    ball = ball.scale([(4.0 / 3.0 * math.pi * radius**3 / ball.volume()) ** (1.0 / 3.0)] * 3)
    return [ball.translate(q) for q in lattice.positions]


def union(parts: list):
    """The union of manifolds, one batch (manifold3d orders the pairs); a failure is a RunFailure line."""
    mf = _manifold()
    if not parts:
        return mf.Manifold()
    solid = mf.Manifold.batch_boolean(parts, mf.OpType.Add)
    _raise_on_error(solid, "the union of the struts and nodes")
    return solid


def _raise_on_error(solid, what: str) -> None:
    status = solid.status()
    if status != _manifold().Error.NoError:
        raise RunFailure(f"{what} failed in manifold3d: {status.name}")


def boolean_lattice(lattice: Lattice, options: SolidOptions):
    """The union of the struts' prisms and the nodes' balls, a Manifold."""
    parts = strut_prisms(lattice, options.strut_radius, options.segments)
    parts += node_balls(lattice, options.ball_radius, options.segments)
    return union(parts)


def finish_with_envelope(solid, lattice: Lattice, options: SolidOptions, skin_inner=None):
    """``solid`` cut to the envelope (``options.clip`` or a skin) and joined to the skin, whose inner surface is
    ``skin_inner`` (vertices, faces) when ``options.shell`` is set."""
    if not options.clip and options.shell is None:
        return solid
    env = lattice.envelope
    envelope = to_manifold(env.vertices, env.faces)
    solid = solid ^ envelope
    _raise_on_error(solid, "clipping to the envelope")
    if options.shell is not None:
        skin = envelope - to_manifold(*skin_inner)
        solid = solid + skin
        _raise_on_error(solid, "joining the skin")
    return solid
