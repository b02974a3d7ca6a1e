"""Mesh defects, counted with NumPy: open and non-manifold edges, degenerate and duplicate faces, shells,
the winding number, and the repair that ``--repair`` runs (with a list of what it changed).

Everything here works on plain arrays (``vertices`` (V, 3) float64, ``faces`` (F, 3) int) or a
``trimesh.Trimesh``; nothing needs scipy. trimesh's winding fix and hole filling use networkx (a declared
dependency); should either fail, the repair says so in its list and the validation after it names the defect.
"""

from __future__ import annotations

import numpy as np
import trimesh

DEGENERATE_ALTITUDE = 1e-7
"""A face whose smallest altitude is below this fraction of the mesh's size (the larger of its bounding-box
diagonal and its largest coordinate) is degenerate: at float32 resolution (2^-23 ~ 1.2e-7) its normal is noise."""
NESTING_MAX_SHELLS = 100
"""Above this many shells their nesting is not analysed (only the whole mesh's orientation is fixed)."""
NESTING_MAX_WORK = 50_000_000
"""...nor when shells x faces exceeds this (the cost of one winding number per shell)."""


def edge_defects(mesh: trimesh.Trimesh) -> tuple[int, int]:
    """(open edges: used by one face, non-manifold edges: used by more than two); (0, 0) when watertight."""
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    return int((counts == 1).sum()), int((counts > 2).sum())


def mesh_size(vertices: np.ndarray) -> float:
    """The length that float32 resolution is relative to: max(bounding-box diagonal, largest |coordinate|)."""
    if len(vertices) == 0:
        return 0.0
    diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    return max(diag, float(np.abs(vertices).max()))


MERGE_TOLERANCE = 1e-10
"""Vertices closer than this fraction of the mesh size are merged (trimesh's own merge uses an absolute 1e-8, which
collapses meshes smaller than about 1e-5 units)."""


def merge_vertices(mesh: trimesh.Trimesh, tolerance: float = MERGE_TOLERANCE) -> trimesh.Trimesh:
    """A copy of ``mesh`` with vertices within ``tolerance`` x its size merged, keeping first-occurrence order
    (the same vertices and faces as trimesh's merge for ordinary meshes, at any scale)."""
    v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    if len(v) == 0:
        return mesh
    q = np.round((v - v.min(axis=0)) / max(mesh_size(v) * tolerance, 1e-300)).astype(np.int64)
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return trimesh.Trimesh(v[first[order]], rank[inverse.ravel()][f], process=False)


def degenerate_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces with a repeated vertex index or an altitude below ``DEGENERATE_ALTITUDE`` x the mesh size."""
    faces = np.asarray(faces)
    if len(faces) == 0:
        return np.zeros(0, bool)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    tri = np.asarray(vertices, np.float64)[faces]
    edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)
    doubled_area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    longest = edges.max(axis=1)
    altitude = np.divide(doubled_area, longest, out=np.zeros_like(longest), where=longest > 0)
    return repeated | (altitude <= DEGENERATE_ALTITUDE * mesh_size(vertices))


def duplicate_faces(faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces over the same three vertices as an earlier face (either winding)."""
    faces = np.asarray(faces)
    if len(faces) == 0:
        return np.zeros(0, bool)
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    dup = np.ones(len(faces), bool)
    dup[first] = False
    return dup


def shell_labels(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, int]:
    """((F,) int shell index of each face, number of shells): faces joined through shared vertices.

    Vectorised union-find: hook each edge's larger root onto the smaller, then compress paths;
    a few rounds for any mesh.
    """
    faces = np.asarray(faces, np.int64)
    if len(faces) == 0:
        return np.zeros(0, np.int64), 0
    parent = np.arange(n_vertices, dtype=np.int64)
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            break
        lo, hi = np.minimum(ra, rb)[differ], np.maximum(ra, rb)[differ]
        np.minimum.at(parent, hi, lo)
        while True:
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    roots = parent[faces[:, 0]]
    _, labels = np.unique(roots, return_inverse=True)
    return labels.ravel(), int(labels.max()) + 1


def signed_volumes(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """(count,) float64 signed volume of each shell (positive: wound outwards)."""
    tri = np.asarray(vertices, np.float64)[faces]
    per_face = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    return np.bincount(labels, weights=per_face, minlength=count)


def winding_numbers(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, block: int = 1 << 16) -> np.ndarray:
    """(P,) float64 generalised winding number of ``points`` (P, 3) w.r.t. the triangles (exact solid angles,
    van Oosterom & Strackee): about 1 inside a closed outward-wound surface, 0 outside. Works in blocks of
    about ``block`` point-face pairs (a few MB)."""
    points = np.atleast_2d(np.asarray(points, np.float64))
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    out = np.zeros(len(points))
    if len(tri) == 0:
        return out
    fstep = min(len(tri), block)
    pstep = max(1, block // fstep)
    for ps in range(0, len(points), pstep):
        p = points[ps:ps + pstep, None, None, :]
        for fs in range(0, len(tri), fstep):
            r = tri[None, fs:fs + fstep] - p  # (P, F, 3 corners, 3)
            n = np.linalg.norm(r, axis=3)
            a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
            det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
            den = (n[:, :, 0] * n[:, :, 1] * n[:, :, 2] + np.einsum("pfi,pfi->pf", a, b) * n[:, :, 2]
                   + np.einsum("pfi,pfi->pf", b, c) * n[:, :, 0] + np.einsum("pfi,pfi->pf", c, a) * n[:, :, 1])
            out[ps:ps + pstep] += np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


def misoriented_shells(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray | None:
    """(count,) bool: shells wound against their nesting (a solid wound inwards, or a cavity wound outwards).

    A shell inside an even number of other shells is a solid and must have positive volume; inside
    an odd number, a cavity, negative. Nesting is decided by the winding number of a point of each
    shell w.r.t. every other shell taken outward-wound. None when there are too many shells to
    analyse (see ``NESTING_MAX_SHELLS``, ``NESTING_MAX_WORK``).
    """
    volumes = signed_volumes(vertices, faces, labels, count)
    if count == 1:
        return volumes < 0
    if count > NESTING_MAX_SHELLS or count * len(faces) > NESTING_MAX_WORK:
        return None
    first_face = np.full(count, -1, np.int64)
    first_face[labels[::-1]] = np.arange(len(faces))[::-1]
    probes = np.asarray(vertices, np.float64)[faces[first_face]].mean(axis=1)  # a point on each shell
    outward = np.where((volumes[labels] < 0)[:, None], faces[:, ::-1], faces)
    depth = np.zeros(count, np.int64)
    for s in range(count):
        w = winding_numbers(probes, vertices, outward[labels == s])
        inside = np.abs(w) > 0.5
        inside[s] = False
        depth += inside
    cavity = depth % 2 == 1
    return np.where(cavity, volumes > 0, volumes < 0)


def repair_mesh(mesh: trimesh.Trimesh) -> list[str]:
    """Try to make ``mesh`` usable, in place; returns what was done, one phrase per change.

    Steps: merge duplicate vertices, drop degenerate and duplicate faces, make the winding
    consistent (trimesh, needs networkx), fill holes of up to four edges (trimesh's default:
    larger holes are left open, since fanning a non-convex hole gives wrong faces).
    """
    done: list[str] = []
    n = len(mesh.vertices)
    merged = merge_vertices(mesh)
    if len(merged.vertices) < n:
        mesh.vertices, mesh.faces = merged.vertices, merged.faces
        done.append(_plural(n - len(mesh.vertices), "duplicate vertex", "merged {}", "duplicate vertices"))
    bad_deg = degenerate_faces(mesh.vertices, mesh.faces)
    bad_dup = duplicate_faces(mesh.faces) & ~bad_deg
    if bad_deg.any() or bad_dup.any():
        mesh.update_faces(~(bad_deg | bad_dup))
        mesh.remove_unreferenced_vertices()
        if bad_deg.any():
            done.append(_plural(int(bad_deg.sum()), "degenerate face", "removed {}"))
        if bad_dup.any():
            done.append(_plural(int(bad_dup.sum()), "duplicate face", "removed {}"))
    if len(mesh.faces) and not mesh.is_winding_consistent:
        before = np.asarray(mesh.faces).copy()
        try:
            trimesh.repair.fix_winding(mesh)
        except Exception as exc:  # networkx missing, or trimesh failing on a broken mesh
            done.append(f"could not fix the winding ({type(exc).__name__}: {exc})")
        else:
            changed = int((np.asarray(mesh.faces) != before).any(axis=1).sum())
            if changed:
                done.append(_plural(changed, "face", "re-wound {}"))
    open_before = edge_defects(mesh)[0] if len(mesh.faces) else 0
    if open_before:
        f0 = len(mesh.faces)
        try:
            trimesh.repair.fill_holes(mesh)
        except Exception as exc:  # trimesh failing on a broken mesh (or networkx missing)
            done.append(f"could not fill the holes ({type(exc).__name__}: {exc})")
            return done
        added, open_after = len(mesh.faces) - f0, edge_defects(mesh)[0]
        if added:
            done.append(f"filled holes with {_plural(added, 'face')} (open edges {open_before} -> {open_after})")
        else:
            done.append(f"could not fill the holes ({open_before} open edges; only holes of 3 or 4 edges are filled)")
    return done


def _plural(k: int, one: str, template: str = "{}", many: str | None = None) -> str:
    return template.format(f"{k} {one if k == 1 else (many or one + 's')}")
