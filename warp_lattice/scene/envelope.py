"""The envelope: a watertight triangle mesh, validated, rotated to Z-up, with its scale L.

Flat functions in the manner of trimesh: :func:`load_envelope` reads a file,
:func:`primitive_envelope` builds a named primitive, both return an :class:`Envelope`.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from warp_lattice.errors import EnvelopeError
from warp_lattice.scene.mesh_checks import (
    DEGENERATE_ALTITUDE,
    degenerate_faces,
    duplicate_faces,
    edge_defects,
    merge_vertices,
    misoriented_shells,
    repair_mesh,
    shell_labels,
    signed_volumes,
)
from warp_lattice.scene.selfintersect import self_intersections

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
    _concave: dict = field(default_factory=dict, repr=False, compare=False)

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

    @functools.cached_property
    def convex(self) -> bool:
        """Whether the envelope is one convex shell (then no segment between two points inside it leaves it)."""
        return bool(self.to_trimesh().is_convex)

    def concave_region(self, reach: float, device="cpu") -> tuple[np.ndarray, np.ndarray]:
        """The part of the surface a segment of length <= ``reach`` between two points inside can leave through:
        (V, 3) float64 vertices and (F, 3) int32 faces of the faces (split to edges of at most reach / 4) with a
        point of the surface within ``reach`` in front of their plane. Empty for a convex envelope.

        A segment leaves through a face F and comes back through a face G within its length, so G has a point in
        front of F's plane and F one in front of G's: both ends of the segment lie within its length of this
        region, and a pair with one end farther from it needs no strut test (see ``kernels.struts``).
        """
        key = float(reach)
        if key not in self._concave:
            self._concave[key] = _concave_region(self.vertices, self.faces, key, device)
        return self._concave[key]

    def concave_mesh(self, device, reach: float):
        """``wp.Mesh`` of :meth:`concave_region` on ``device`` (None where the region is empty), built once."""
        import warp as wp

        key = (str(device), float(reach))
        if key not in self._warp_meshes:
            v, f = self.concave_region(reach, device)
            self._warp_meshes[key] = None if len(f) == 0 else wp.Mesh(
                points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=device),
                indices=wp.array(f.astype(np.int32).ravel(), dtype=wp.int32, device=device))
        return self._warp_meshes[key]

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

    def signed_distance(self, points: np.ndarray, device="cpu", winding_accuracy: float = 2.0) -> np.ndarray:
        """(K,) float64 distance of each of the (K, 3) ``points`` to the surface: positive outside, negative inside
        (the kernels' inside test, float32 positions)."""
        import warp as wp

        from warp_lattice.kernels import boundary

        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        if len(pts) == 0:
            return np.zeros(0)
        lo, hi = self.bounds
        reach = float(4.0 * np.linalg.norm(hi - lo) + np.abs(pts).max() + 1.0)
        out = wp.zeros(len(pts), dtype=wp.float32, device=device)
        wp.launch(boundary.signed_distance, len(pts),
                  inputs=[self.warp_mesh(device).id, wp.array(pts, dtype=wp.vec3, device=device), reach, 1e-3,
                          winding_accuracy, 0], outputs=[out], device=device)
        return out.numpy().astype(np.float64)


def _concave_region(vertices: np.ndarray, faces: np.ndarray, reach: float, device="cpu") -> tuple[np.ndarray,
                                                                                                   np.ndarray]:
    """See :meth:`Envelope.concave_region`: every face split to edges of at most h = reach / 4; a piece is kept
    when a vertex within reach + 3 h of its centre lies in front of its plane by more than 1e-6 h (a Warp kernel
    over a hash grid of the vertices). A point Q in front within reach of a point P of the piece lies
    on a piece whose centre is within reach + 2 h of this one's, and one of that piece's vertices is in front where
    Q is: within reach + 3 h."""
    import warp as wp

    from warp_lattice.kernels import struts

    if trimesh.Trimesh(vertices, faces, process=False).is_convex:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    h = 0.25 * reach
    v, f = trimesh.remesh.subdivide_to_size(vertices, faces, max_edge=h, max_iter=40)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    radius = reach + 3.0 * h
    lo, hi = v.min(axis=0), v.max(axis=0)
    dims = np.clip(np.ceil((hi - lo) / radius).astype(int) + 1, 1, 128)
    wp.init()
    grid = wp.HashGrid(*[int(k) for k in dims], device=device)
    points = wp.array((v - lo).astype(np.float32), dtype=wp.vec3, device=device)
    grid.build(points, radius)
    facing = wp.zeros(len(f), dtype=wp.int32, device=device)
    wp.launch(struts.faces_facing, len(f), inputs=[grid.id, points,
                                                   wp.array((tri.mean(axis=1) - lo).astype(np.float32), dtype=wp.vec3,
                                                            device=device),
                                                   wp.array(normal.astype(np.float32), dtype=wp.vec3, device=device),
                                                   radius, 1e-6 * h], outputs=[facing], device=device)
    keep = f[facing.numpy().astype(bool)]
    used, inverse = np.unique(keep.ravel(), return_inverse=True)
    return v[used], inverse.reshape(-1, 3).astype(np.int32)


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
    return validated_envelope(m, f"primitive:{name}", up_axis="z", repair=False)


MAX_MESH_BYTES = 8e9
"""The largest mesh file read (trimesh holds it in memory, several times over while loading)."""


def load_envelope(path: str | Path, up_axis: str = "z", repair: bool = False) -> Envelope:
    """Read a mesh file, validate it (see :func:`validated_envelope`) and rotate it to Z-up."""
    path = Path(path)
    if path.is_dir():
        raise EnvelopeError(f"envelope mesh {str(path)!r} is a folder, not a mesh file")
    from warp_lattice.files import check_input

    check_input(path, "envelope mesh", EnvelopeError, MAX_MESH_BYTES)  # a FIFO or a device is refused unopened
    try:  # unprocessed first: processing would silently drop faces on non-finite vertices
        if path.suffix.lower() == ".3dm":
            from warp_lattice.scene.rhino_envelope import read_3dm_mesh

            loaded = read_3dm_mesh(path)
        else:
            loaded = trimesh.load(str(path), force="mesh", process=False)
    except EnvelopeError:
        raise
    except Exception as exc:  # trimesh raises many kinds; all mean "cannot read"
        raise EnvelopeError(f"envelope mesh {str(path)!r} cannot be read: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise EnvelopeError(f"envelope mesh {str(path)!r} holds no triangles")
    _check_finite(loaded, str(path))
    return validated_envelope(merge_vertices(loaded), str(path), up_axis=up_axis, repair=repair)


FLOAT32_EPS = 2.0**-23
"""Relative spacing of float32 numbers: the kernels' positions resolve |x| * FLOAT32_EPS."""
MIN_SCALE, MAX_REACH = 1e-9, 1e9
"""Smallest L and largest |coordinate| (scene units) the float32 kernels handle: runs of the same box scaled from
1e-9 to 1e9 give the same lattice; at 1e10 the winding number's products of three lengths start to overflow."""


def validated_envelope(mesh: trimesh.Trimesh, source: str, up_axis: str = "z", repair: bool = False) -> Envelope:
    """Check ``mesh`` and turn it into an :class:`Envelope`; each problem is one :class:`EnvelopeError` line.

    In order: non-finite vertices; with ``repair``, trimesh's repair (a warning says what it
    did); a flat mesh; degenerate faces; duplicate faces; open or non-manifold edges;
    inconsistent winding; zero volume; L below 1e-9 or coordinates beyond 1e9. Then, with a warning each:
    several shells (filled together as one volume); shells wound against their nesting,
    or the whole mesh inside out (flipped); crossing faces (see :mod:`warp_lattice.scene.selfintersect`).
    """
    _check_finite(mesh, source)
    repaired = " even after --repair" if repair else ""
    if repair:
        done = repair_mesh(mesh)
        what = "; ".join(done) if done else "nothing needed repair"
        warnings.warn(f"envelope mesh {source!r} --repair: {what}", stacklevel=3)
    vertices, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    centred = vertices - vertices.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False) if len(centred) >= 3 else np.zeros(3)
    if len(sv) < 3 or sv[2] <= 1e-9 * max(sv[0], 1e-300):
        raise EnvelopeError(f"envelope mesh {source!r} encloses no volume: its vertices lie in a plane or a line")
    reach, size = float(np.abs(vertices).max()), float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    if reach * FLOAT32_EPS > 1e-4 * size:
        raise EnvelopeError(f"envelope mesh {source!r} lies too far from the origin for float32 positions: coordinates "
                            f"up to {reach:.3g} resolve only {reach * FLOAT32_EPS:.3g}, against a size of {size:.3g}; "
                            "move it near the origin")
    n_deg = int(degenerate_faces(vertices, faces).sum())
    if n_deg:
        raise EnvelopeError(f"envelope mesh {source!r} has {n_deg} degenerate face{'s' * (n_deg != 1)} (zero area or "
                            f"an altitude below {DEGENERATE_ALTITUDE:g} of its size){repaired or ' (try --repair)'}")
    n_dup = int(duplicate_faces(faces).sum())
    if n_dup:
        raise EnvelopeError(f"envelope mesh {source!r} has {n_dup} duplicate face{'s' * (n_dup != 1)} "
                            f"(the same three vertices){repaired or ' (try --repair)'}")
    if not mesh.is_watertight:
        raise EnvelopeError(f"envelope mesh {source!r} is not watertight{repaired}: "
                            f"{_edge_defect_text(*edge_defects(mesh), repair)}")
    if not mesh.is_winding_consistent:
        raise EnvelopeError(f"envelope mesh {source!r} has inconsistent face winding{repaired or ' (try --repair)'}")
    labels, shells = shell_labels(faces, len(vertices))
    volumes = signed_volumes(vertices, faces, labels, shells)
    if not np.isfinite(volumes).all() or np.abs(volumes).sum() <= 1e-12 * max(mesh.scale, 1e-300) ** 3:
        raise EnvelopeError(f"envelope mesh {source!r} encloses no volume")
    faces = _orient_shells(vertices, faces, labels, shells, volumes, source)
    net = float(signed_volumes(vertices, faces, labels, shells).sum())
    if net <= 1e-9 * float(np.abs(volumes).sum()):
        raise EnvelopeError(f"envelope mesh {source!r} encloses no net volume: read by their nesting as solids and "
                            f"cavities, its {shells} shells cancel (overlapping shells? a boolean union in a modelling "
                            "tool fixes it)")
    scale = net ** (1.0 / 3.0)
    if scale < MIN_SCALE or reach > MAX_REACH:
        what = f"has L = {scale:.3g} (edge of the cube of its volume)" if scale < MIN_SCALE else \
            f"reaches {reach:.3g} from the origin"
        raise EnvelopeError(f"envelope mesh {source!r} {what}: the float32 kernels need L >= {MIN_SCALE:g} and "
                            f"coordinates within {MAX_REACH:g}; rescale it (meters_per_unit keeps the real size)")
    _warn_self_intersections(vertices, faces, source)
    perm = _TO_Z_UP[up_axis]
    return Envelope(vertices=vertices[:, perm].copy(), faces=faces.astype(np.int32), source=source)


def _edge_defect_text(n_open: int, n_shared: int, repair: bool) -> str:
    """What is wrong with the edges, and the hint that fits it: holes (open edges) can be filled by --repair up to
    4 edges; an edge shared by three or more faces (non-manifold) is no hole, and --repair does not change it."""
    parts, hints = [], []
    if n_open:
        parts.append(f"{n_open} open edge{'s' * (n_open != 1)} (holes)")
        hints.append("holes of more than 4 edges must be closed in a modelling tool" if repair else "try --repair")
    if n_shared:
        parts.append(f"{n_shared} edge{'s' * (n_shared != 1)} shared by more than two faces (non-manifold)")
        hints.append("delete the extra faces, or separate the solids that meet along an edge, in a modelling tool"
                     + ("" if repair else "; --repair does not change them"))
    return f"{' and '.join(parts)} ({'; '.join(hints)})"


def _check_finite(mesh: trimesh.Trimesh, source: str) -> None:
    vertices = np.asarray(mesh.vertices)
    used = np.unique(np.asarray(mesh.faces).ravel()) if len(mesh.faces) else np.zeros(0, np.int64)
    if len(used) and (used.min() < 0 or used.max() >= len(vertices)):
        raise EnvelopeError(f"envelope mesh {source!r} has faces that refer to missing vertices")
    bad = ~np.isfinite(vertices[used]).all(axis=1)
    if bad.any():
        k = int(bad.sum())
        raise EnvelopeError(f"envelope mesh {source!r} has {k} vert{'ices' if k > 1 else 'ex'} with non-finite "
                            f"coordinates (NaN or Inf, e.g. vertex {int(used[bad][0])})")


def _orient_shells(vertices, faces, labels, shells, volumes, source) -> np.ndarray:
    """Flip shells wound against their nesting (warning), or the whole mesh when it is inside out."""
    wrong = misoriented_shells(vertices, faces, labels, shells)
    note = ""
    if wrong is None:  # too many shells to analyse nesting: only the whole mesh's orientation
        wrong = np.full(shells, volumes.sum() < 0)
        note = f" (nesting of {shells} shells not analysed: too many)"
    if shells > 1:
        cavities = int((np.where(wrong, -volumes, volumes) < 0).sum())
        cav = f", {cavities} of them cavities" if cavities else ""
        warnings.warn(f"envelope mesh {source!r} has {shells} disconnected shells{cav}: they are filled together as "
                      f"one volume (nodes spread by volume; no node count per shell is promised){note}", stacklevel=4)
    if wrong.all():
        warnings.warn(f"envelope mesh {source!r} is wound inside out; faces were flipped", stacklevel=4)
    elif wrong.any():
        warnings.warn(f"envelope mesh {source!r}: {int(wrong.sum())} of {shells} shells were wound against their "
                      f"nesting (a solid inwards or a cavity outwards); their faces were flipped", stacklevel=4)
    if wrong.any():
        faces = faces.copy()
        flip = wrong[labels]
        faces[flip] = faces[flip][:, ::-1]
    return faces


def _warn_self_intersections(vertices, faces, source) -> None:
    found = self_intersections(vertices, faces)
    if found.crossing_pairs:
        a, b = found.example
        sample = (f" (checked {found.tested} of about {found.candidates} candidate pairs, "
                  f"{found.faces_checked} of {found.faces} faces)") if found.capped else ""
        warnings.warn(f"envelope mesh {source!r} intersects itself: {found.crossing_pairs} pairs of faces cross, "
                      f"e.g. faces {a} and {b}{sample}; inside is where the winding number is above 1/2, which may not "
                      "be the volume you meant (a boolean union in a modelling tool fixes it)", stacklevel=4)
