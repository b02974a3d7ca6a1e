"""A cheap self-intersection test for triangle meshes, vectorised with NumPy (no trimesh extras needed).

Method:

1. *Candidates*: every face's bounding box is entered into a uniform grid of cell ``h`` (the
   median face size, doubled until the entries stay below ``8 F``); faces sharing a cell whose
   boxes overlap are candidate pairs. Pairs that share a vertex are dropped: neighbours touch
   by construction (so a fold through a shared vertex is not reported).
2. *Exact test*: two non-coplanar triangles cross iff an edge of one pierces the other, so each
   pair gets six segment-triangle tests (Moeller-Trumbore): the hit strictly inside the segment
   (relative tolerance ``1e-9``), inside the triangle or on its border (so an edge through an
   edge counts). A vertex resting on a face and coplanar overlaps are not counted.

Cost: O(F log F) for the candidates plus the pairs, about 1 s per 100,000 faces on one core. Above
``max_faces`` (250,000) a random sample of that many faces is checked, and at most ``max_pairs``
(2 million) candidate pairs are tested; the result then says so (``capped``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = 1e-9
"""Relative tolerance: hits this close to a segment end or a triangle edge do not count."""


@dataclass(frozen=True)
class SelfIntersections:
    """What :func:`self_intersections` found."""

    crossing_pairs: int
    """Pairs of faces found to cross (among those tested)."""
    example: tuple[int, int] | None
    """One crossing pair of face indices."""
    candidates: int
    """Candidate pairs (overlapping boxes, no shared vertex); an estimate when capped."""
    tested: int
    """Pairs tested (== candidates unless capped)."""
    faces: int = 0
    """Faces of the mesh."""
    faces_checked: int = 0
    """Faces taking part (a random sample of ``max_faces`` on bigger meshes)."""

    @property
    def capped(self) -> bool:
        return self.tested < self.candidates or self.faces_checked < self.faces


def self_intersections(vertices: np.ndarray, faces: np.ndarray, max_pairs: int = 2_000_000,
                       max_faces: int = 250_000, seed: int = 0) -> SelfIntersections:
    """Count crossing face pairs of the mesh (``vertices`` (V, 3), ``faces`` (F, 3)); see the module docstring.

    Meshes of more than ``max_faces`` faces are checked on a random sample of that many faces (about
    2.5 s on one core); at most ``max_pairs`` candidate pairs are tested.
    """
    v = np.asarray(vertices, np.float64)
    f_all = np.asarray(faces, np.int64)
    n_all = len(f_all)
    rng = np.random.default_rng(seed)
    chosen = np.sort(rng.choice(n_all, max_faces, replace=False)) if n_all > max_faces else np.arange(n_all)
    f = f_all[chosen]
    if len(f) < 2:
        return SelfIntersections(0, None, 0, 0, n_all, len(f))
    tri = v[f]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    pairs, fraction = _candidate_pairs(lo, hi, 4 * max_pairs, rng)
    shares = (f[pairs[:, 0], :, None] == f[pairs[:, 1], None, :]).any(axis=(1, 2))
    pairs = pairs[~shares]
    candidates = int(round(len(pairs) / fraction))
    if len(pairs) > max_pairs:
        pairs = pairs[rng.choice(len(pairs), max_pairs, replace=False)]
    hits = np.zeros(len(pairs), bool)
    for s in range(0, len(pairs), 200_000):
        p = pairs[s:s + 200_000]
        hits[s:s + 200_000] = triangles_cross(tri[p[:, 0]], tri[p[:, 1]])
    found = chosen[pairs[hits]]
    example = (int(found[0, 0]), int(found[0, 1])) if len(found) else None
    return SelfIntersections(int(hits.sum()), example, candidates, len(pairs), n_all, len(f))


def triangles_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) bool for triangle pairs ``a``, ``b`` (P, 3, 3): an edge of one pierces the other's interior."""
    hit = np.zeros(len(a), bool)
    for k in range(3):
        hit |= _segment_hits_triangle(a[:, k], a[:, (k + 1) % 3], b)
        hit |= _segment_hits_triangle(b[:, k], b[:, (k + 1) % 3], a)
    return hit


def _segment_hits_triangle(p0: np.ndarray, p1: np.ndarray, tri: np.ndarray) -> np.ndarray:
    d = p1 - p0
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) * np.linalg.norm(d, axis=1)
    ok = np.abs(det) > EPS * scale
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    tvec = p0 - tri[:, 0]
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    w = np.einsum("ij,ij->i", d, qvec) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    return ok & (u >= -EPS) & (w >= -EPS) & (u + w <= 1 + EPS) & (t > EPS) & (t < 1 - EPS)


def _candidate_pairs(lo: np.ndarray, hi: np.ndarray, limit: int, rng: np.random.Generator):
    """((P, 2) int64 pairs i < j of faces whose bounding boxes overlap, found through a uniform grid; the fraction
    of the grid's pairs looked at: 1, or ``limit`` / their number when there are more than ``limit``)."""
    n = len(lo)
    size = (hi - lo).max(axis=1)
    extent = float((hi.max(axis=0) - lo.min(axis=0)).max())
    h = max(float(np.median(size)), extent * 1e-6, 1e-300)
    origin = lo.min(axis=0)
    while True:
        c_lo = np.floor((lo - origin) / h).astype(np.int64)
        c_hi = np.floor((hi - origin) / h).astype(np.int64)
        span = c_hi - c_lo + 1
        per_face = span.prod(axis=1)
        if per_face.sum() <= 8 * n + 64:
            break
        h *= 2.0
    dims = c_hi.max(axis=0) + 1
    total = int(per_face.sum())
    face = np.repeat(np.arange(n), per_face)
    k = np.arange(total) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    sx, sy = span[face, 0], span[face, 1]
    cx = c_lo[face, 0] + k % sx
    cy = c_lo[face, 1] + (k // sx) % sy
    cz = c_lo[face, 2] + k // (sx * sy)
    key = (cz * dims[1] + cy) * dims[0] + cx
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    group_end = np.r_[np.flatnonzero(np.diff(key)) + 1, total]
    end = np.repeat(group_end, np.diff(np.r_[0, group_end]))
    count = end - np.arange(total) - 1  # entries after each one in its cell
    raw = int(count.sum())
    if raw <= limit:
        first = np.repeat(np.arange(total), count)
        second = first + 1 + (np.arange(raw) - np.repeat(np.cumsum(count) - count, count))
        fraction = 1.0
    else:  # a uniform sample of the cell pairs, never all of them in memory
        starts = np.cumsum(count) - count
        pick = np.sort(rng.choice(raw, limit, replace=False))
        first = np.searchsorted(np.cumsum(count), pick, side="right")
        second = first + 1 + (pick - starts[first])
        fraction = limit / raw
    i, j = face[first], face[second]
    cell = key[first]
    overlap = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    i, j, cell = i[overlap], j[overlap], cell[overlap]
    # a pair shares several cells when both boxes span them: keep it in one, the cell of its overlap's low corner
    corner = np.floor((np.maximum(lo[i], lo[j]) - origin) / h).astype(np.int64)
    own = (corner[:, 2] * dims[1] + corner[:, 1]) * dims[0] + corner[:, 0] == cell
    i, j = i[own], j[own]
    pairs = np.column_stack([np.minimum(i, j), np.maximum(i, j)])
    return pairs, fraction
