"""Beyond the thesis: angles at nodes, near-crossing struts and conformance to the envelope.

Lengths are scene units, angles degrees.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import Envelope

PAIR_CHUNK = 20000
"""Struts per chunk of the near-crossing search (bounds its memory)."""


def node_angles(lattice: Lattice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles between the struts meeting at each node.

    Returns:
        ``node`` (P,) int64 and ``angle`` (P,) float64 degrees in [0, 180], one entry per pair of
        struts sharing a node (a node of valence v has v (v - 1) / 2), and ``smallest`` (N,)
        float64, the smallest angle at each node (NaN below valence 2).
    """
    n = lattice.n_nodes
    e = lattice.edges.astype(np.int64)
    p = lattice.positions
    node = np.concatenate([e[:, 0], e[:, 1]])
    other = np.concatenate([e[:, 1], e[:, 0]])
    order = np.argsort(node, kind="stable")
    node, other = node[order], other[order]
    d = p[other] - p[node]
    length = np.linalg.norm(d, axis=1, keepdims=True)
    u = np.divide(d, length, out=np.zeros_like(d), where=length > 0)
    val = np.bincount(node, minlength=n)
    start = np.concatenate([[0], np.cumsum(val)[:-1]])
    nodes_out, angles_out = [], []
    for v in np.unique(val[val >= 2]):
        who = np.flatnonzero(val == v)
        a, b = np.triu_indices(int(v), k=1)
        ia, ib = start[who][:, None] + a, start[who][:, None] + b  # (k, pairs)
        cos = np.clip(np.einsum("kpi,kpi->kp", u[ia], u[ib]), -1.0, 1.0)
        angles_out.append(np.degrees(np.arccos(cos)).ravel())
        nodes_out.append(np.repeat(who, len(a)))
    if not angles_out:
        return np.zeros(0, np.int64), np.zeros(0), np.full(n, np.nan)
    nodes_arr, angles_arr = np.concatenate(nodes_out), np.concatenate(angles_out)
    smallest = np.full(n, np.inf)
    np.minimum.at(smallest, nodes_arr, angles_arr)
    smallest[np.isinf(smallest)] = np.nan
    return nodes_arr, angles_arr, smallest


def angle_measurements(lattice: Lattice, threshold_deg: float = 30.0) -> dict:
    """Angles between struts at nodes, degrees, JSON-ready.

    Returns:
        ``pairs`` (strut pairs sharing a node), ``mean`` (over all pairs), ``min`` (the global
        smallest angle), ``mean_smallest`` (mean over nodes of valence >= 2 of their smallest
        angle), ``min_node`` (the node of the global minimum), ``below_threshold`` (pairs with an
        angle under ``threshold_deg``), ``threshold_deg``; None where there is no pair.
    """
    nodes, angles, smallest = node_angles(lattice)
    if len(angles) == 0:
        return {"pairs": 0, "mean": None, "min": None, "mean_smallest": None, "min_node": None,
                "below_threshold": 0, "threshold_deg": threshold_deg}
    k = int(np.argmin(angles))
    return {
        "pairs": int(len(angles)),
        "mean": float(angles.mean()),
        "min": float(angles[k]),
        "mean_smallest": float(np.nanmean(smallest)),
        "min_node": int(nodes[k]),
        "below_threshold": int(np.count_nonzero(angles < threshold_deg)),
        "threshold_deg": threshold_deg,
    }


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """(K,) float64: distance between segments [p1, q1] and [p2, q2], each (K, 3), vectorised.

    The closest points of the two lines, clamped to the segments (Ericson, Real-Time Collision
    Detection, 5.1.9); parallel and zero-length segments are handled.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b
    general = denom > 1e-12 * np.maximum(a * e, tiny)
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    s = np.where(a > tiny, s, 0.0)
    s = np.where((e <= tiny) & (a > tiny), np.clip(-c / np.maximum(a, tiny), 0.0, 1.0), s)
    t = np.where(e > tiny, (b * s + f) / np.maximum(e, tiny), 0.0)
    low, high = t < 0.0, t > 1.0
    t = np.clip(t, 0.0, 1.0)
    s = np.where(low & (a > tiny), np.clip(-c / np.maximum(a, tiny), 0.0, 1.0), s)
    s = np.where(high & (a > tiny), np.clip((b - c) / np.maximum(a, tiny), 0.0, 1.0), s)
    return np.linalg.norm((p1 + s[:, None] * d1) - (p2 + t[:, None] * d2), axis=1)


def strut_clearance(lattice: Lattice, tolerance: float | None = None, radius_factor: float = 2.0) -> dict:
    """The smallest distance between two struts that share no node, and the near-crossings.

    Candidate pairs are struts whose midpoints lie within ``radius_factor * max_length`` of each
    other (a cKDTree on midpoints, processed in chunks of ``PAIR_CHUNK`` struts). Two struts
    farther apart than that are at least ``(radius_factor - 1) * max_length`` apart, so the
    minimum is exact when it is below that (``exact``); otherwise it is the minimum over
    candidates and the true one is at least ``(radius_factor - 1) * max_length``.

    Args:
        tolerance: near-crossing distance, scene units (default 5% of the mean strut length).

    Returns:
        ``min_distance`` (scene units, None without a non-adjacent pair), ``min_distance_rel``
        (over the mean length), ``closest_pair`` (two strut indices), ``tolerance``,
        ``pairs_below_tolerance``, ``candidate_pairs`` (non-adjacent pairs examined), ``exact``.
    """
    e = lattice.edges.astype(np.int64)
    lengths = lattice.lengths()
    mean = float(lengths.mean()) if len(lengths) else 0.0
    tol = 0.05 * mean if tolerance is None else float(tolerance)
    out = {"min_distance": None, "min_distance_rel": None, "closest_pair": None, "tolerance": tol,
           "pairs_below_tolerance": 0, "candidate_pairs": 0, "exact": True}
    if len(e) < 2:
        return out
    p = lattice.positions
    a, b = p[e[:, 0]], p[e[:, 1]]
    mid = 0.5 * (a + b)
    tree = cKDTree(mid)
    radius = radius_factor * float(lengths.max())
    best, best_pair, below, examined = np.inf, None, 0, 0
    for lo in range(0, len(e), PAIR_CHUNK):
        hi = min(lo + PAIR_CHUNK, len(e))
        near = cKDTree(mid[lo:hi]).sparse_distance_matrix(tree, radius, output_type="ndarray")
        i, j = near["i"].astype(np.int64) + lo, near["j"].astype(np.int64)
        keep = (j > i) & (e[i, 0] != e[j, 0]) & (e[i, 0] != e[j, 1]) & (e[i, 1] != e[j, 0]) & (e[i, 1] != e[j, 1])
        i, j = i[keep], j[keep]
        if len(i) == 0:
            continue
        dist = segment_distances(a[i], b[i], a[j], b[j])
        examined += len(i)
        below += int(np.count_nonzero(dist < tol))
        k = int(np.argmin(dist))
        if dist[k] < best:
            best, best_pair = float(dist[k]), [int(i[k]), int(j[k])]
    if best_pair is None:
        out["exact"] = False
        return out
    out.update(min_distance=best, min_distance_rel=best / mean if mean > 0 else None, closest_pair=best_pair,
               pairs_below_tolerance=below, candidate_pairs=examined,
               exact=bool(best <= (radius_factor - 1.0) * float(lengths.max())))
    return out


def sample_surface(envelope: Envelope, count: int, seed: int = 0) -> np.ndarray:
    """(count, 3) float64 points uniform on the envelope's surface (area-weighted faces, seeded)."""
    v = envelope.vertices[envelope.faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    face = rng.choice(len(area), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    return np.einsum("kj,kji->ki", w, v[face])


def conformance(lattice: Lattice, envelope: Envelope | None = None, l0: float | None = None,
                samples: int = 20000, seed: int = 0) -> dict:
    """How closely the lattice reaches the envelope: surface-to-nearest-node distances.

    ``samples`` points uniform on the envelope's surface (:func:`sample_surface`); for each the
    distance to the nearest node (cKDTree).

    Args:
        envelope: defaults to ``lattice.envelope``.
        l0: reference length (scene units); defaults to the mean strut length.

    Returns:
        ``available`` (False without an envelope or nodes, and then ``reason``), ``samples``,
        ``seed``, ``reference_length`` and its ``reference`` ("l0" or "mean_length"),
        ``max_distance``, ``mean_distance`` (scene units), both ``_rel`` (over the reference
        length), ``fraction_within`` (share of the surface within the reference length of a node).
    """
    env = envelope if envelope is not None else lattice.envelope
    if env is None:
        return {"available": False, "reason": "no envelope"}
    if lattice.n_nodes == 0:
        return {"available": False, "reason": "no nodes"}
    if l0 is not None:
        ref, name = float(l0), "l0"
    else:
        ref, name = (float(lattice.lengths().mean()) if lattice.n_edges else 0.0), "mean_length"
    pts = sample_surface(env, samples, seed)
    dist, _ = cKDTree(lattice.positions).query(pts)
    rel = (lambda x: x / ref) if ref > 0 else (lambda x: None)
    return {
        "available": True,
        "samples": samples,
        "seed": seed,
        "reference": name,
        "reference_length": ref,
        "max_distance": float(dist.max()),
        "mean_distance": float(dist.mean()),
        "max_distance_rel": rel(float(dist.max())),
        "mean_distance_rel": rel(float(dist.mean())),
        "fraction_within": float(np.mean(dist <= ref)),
    }


def considerations(lattice: Lattice, l0: float | None = None, tolerance: float | None = None,
                   samples: int = 20000, seed: int = 0) -> dict:
    """``angles`` (:func:`angle_measurements`), ``clearance`` (:func:`strut_clearance`) and
    ``conformance`` (:func:`conformance`) in one JSON-ready dict."""
    return {
        "angles": angle_measurements(lattice),
        "clearance": strut_clearance(lattice, tolerance),
        "conformance": conformance(lattice, l0=l0, samples=samples, seed=seed),
    }
