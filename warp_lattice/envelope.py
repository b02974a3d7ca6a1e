"""The envelope: a watertight triangle mesh, validated, rotated to Z-up, with its scale L.

Flat functions in the manner of trimesh: :func:`load_envelope` reads a file,
:func:`primitive_envelope` builds a named primitive, both return an :class:`Envelope`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .errors import EnvelopeError

_AXES = {"x": 0, "y": 1, "z": 2}
# cyclic permutations (proper rotations) that carry the named axis onto Z
_TO_Z_UP = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}


@dataclass
class Envelope:
    """A closed, outward-wound triangle mesh in the simulation frame (Z up).

    Attributes:
        vertices: (V, 3) float64, scene units.
        faces: (F, 3) int32, counter-clockwise seen from outside.
        source: where it came from (a path or ``primitive:NAME``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str = ""
    _warp_meshes: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def volume(self) -> float:
        """Enclosed volume, scene units cubed."""
        v = self.vertices[self.faces]
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)

    @property
    def scale(self) -> float:
        """L: the edge of the cube of equal volume (1000 for the thesis's cube)."""
        return self.volume ** (1.0 / 3.0)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: lower and upper corners of the bounding box."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def area(self) -> float:
        """Surface area, scene units squared."""
        v = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum())

    def to_trimesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def warp_mesh(self, device):
        """The ``wp.Mesh`` (with winding-number support) on ``device``, built once per device."""
        import warp as wp

        key = str(device)
        if key not in self._warp_meshes:
            self._warp_meshes[key] = wp.Mesh(
                points=wp.array(self.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                indices=wp.array(self.faces.astype(np.int32).ravel(), dtype=wp.int32, device=device),
                support_winding_number=True,
            )
        return self._warp_meshes[key]


def primitive_mesh(name: str, size: float) -> trimesh.Trimesh:
    """A named primitive of characteristic ``size``, centred on the origin, Z up.

    box: side; sphere: diameter; tetrahedron: edge; torus: outer diameter (tube diameter size/3,
    axis Z); dumbbell: length along X of two balls (diameter 0.44 size) joined by a neck of
    diameter 0.12 size (the thesis's bottleneck).
    """
    if name == "box":
        return trimesh.creation.box(extents=(size, size, size))
    if name == "sphere":
        return trimesh.creation.icosphere(subdivisions=4, radius=size / 2)
    if name == "tetrahedron":
        a = size / math.sqrt(8.0)
        v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * a
        v -= v.mean(axis=0)
        f = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
        m = trimesh.Trimesh(v, f, process=False)
        if m.volume < 0:
            m.invert()
        return m
    if name == "torus":
        return trimesh.creation.torus(major_radius=size / 3, minor_radius=size / 6, major_sections=64,
                                      minor_sections=32)
    if name == "dumbbell":
        rb, rn = 0.22 * size, 0.06 * size
        c = size / 2 - rb
        z = np.concatenate([np.linspace(-size / 2, size / 2, 121)])
        r = np.full_like(z, 0.0)
        for zc in (-c, c):
            inside = np.abs(z - zc) <= rb
            r[inside] = np.maximum(r[inside], np.sqrt(np.maximum(rb**2 - (z[inside] - zc) ** 2, 0.0)))
        r[np.abs(z) <= c] = np.maximum(r[np.abs(z) <= c], rn)
        r[0] = r[-1] = 0.0
        m = trimesh.creation.revolve(np.column_stack([r, z]), sections=48)
        m.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (0, 1, 0)))
        m.merge_vertices()
        if m.volume < 0:
            m.invert()
        return m
    raise EnvelopeError(f"unknown primitive {name!r}")


def primitive_envelope(name: str, size: float) -> Envelope:
    """An :class:`Envelope` of a named primitive (see :func:`primitive_mesh`)."""
    m = primitive_mesh(name, size)
    return _validated(m, f"primitive:{name}", up_axis="z", repair=False)


def load_envelope(path: str | Path, up_axis: str = "z", repair: bool = False) -> Envelope:
    """Read a mesh file, validate it (watertight, finite, positive volume) and rotate it to Z-up."""
    path = Path(path)
    if not path.is_file():
        raise EnvelopeError(f"envelope mesh {str(path)!r} does not exist")
    if path.stat().st_size == 0:
        raise EnvelopeError(f"envelope mesh {str(path)!r} is an empty file")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds; all mean "cannot read"
        raise EnvelopeError(f"envelope mesh {str(path)!r} cannot be read: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise EnvelopeError(f"envelope mesh {str(path)!r} holds no triangles")
    return _validated(loaded, str(path), up_axis=up_axis, repair=repair)


def edge_defects(mesh: trimesh.Trimesh) -> tuple[int, int]:
    """(open edges: used by one face, non-manifold edges: used by more than two); (0, 0) when watertight."""
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    return int((counts == 1).sum()), int((counts > 2).sum())


def open_edge_count(mesh: trimesh.Trimesh) -> int:
    """Number of edges used by exactly one face (0 for a watertight mesh)."""
    return edge_defects(mesh)[0]


def _validated(mesh: trimesh.Trimesh, source: str, up_axis: str, repair: bool) -> Envelope:
    if not np.all(np.isfinite(mesh.vertices)):
        raise EnvelopeError(f"envelope mesh {source!r} has non-finite vertex coordinates")
    if repair:
        mesh.merge_vertices()
        mesh.update_faces(mesh.nondegenerate_faces())
        trimesh.repair.fix_winding(mesh)
        trimesh.repair.fill_holes(mesh)
    centred = np.asarray(mesh.vertices) - np.asarray(mesh.vertices).mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False) if len(centred) >= 3 else np.zeros(3)
    if len(sv) < 3 or sv[2] <= 1e-9 * max(sv[0], 1e-300):
        raise EnvelopeError(f"envelope mesh {source!r} encloses no volume: its vertices lie in a plane or a line")
    if not mesh.is_watertight:
        n_open, n_shared = edge_defects(mesh)
        many = f" and {n_shared} edges shared by more than two faces" if n_shared else ""
        raise EnvelopeError(f"envelope mesh {source!r} is not watertight: {n_open} open edges{many} (try --repair)")
    if not mesh.is_winding_consistent:
        raise EnvelopeError(f"envelope mesh {source!r} has inconsistent face winding (try --repair)")
    volume = mesh.volume
    if not math.isfinite(volume) or abs(volume) <= 1e-12 * max(mesh.scale, 1e-300) ** 3:
        raise EnvelopeError(f"envelope mesh {source!r} encloses no volume")
    if volume < 0:
        warnings.warn(f"envelope mesh {source!r} is wound inside out; faces were flipped", stacklevel=3)
        mesh.invert()
    perm = _TO_Z_UP[up_axis]
    vertices = np.asarray(mesh.vertices, dtype=np.float64)[:, perm]
    return Envelope(vertices=vertices, faces=np.asarray(mesh.faces, dtype=np.int32), source=source)
