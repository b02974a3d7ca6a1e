"""Bracing: the fewest, shortest struts that make a lattice infinitesimally rigid.

A strut (i, j) adds the row r = (e_i - e_j) (x) u, u = (p_i - p_j) / |p_i - p_j|, to the rigidity matrix; the
mechanisms that survive it are those of the null-space basis U orthogonal to c = U^T r, so a strut removes one
dimension of the null space when c != 0 and none otherwise. No bracing can use fewer struts than there are
mechanisms, and the greedy below adds exactly that many, each independent of the ones before (its ``projection``,
|c| / |r|, is recorded and positive):

1. candidates: pairs of nodes not yet joined within ``radius`` mean strut lengths (a k-d tree), at least one end of
   which moves in some mechanism;
2. the chosen one has the largest projection onto the remaining null space, the shortest first among those within
   ``equal_tol`` of it; a candidate that would take a node past ``valence_max`` is used only when no other removes a
   mechanism (its nodes are reported), one that leaves the envelope by more than ``exit_tol`` mean lengths never;
3. the basis is reduced to c's complement (a Householder reflection, no new eigensolve) and 2 repeats until none is
   left; when no candidate within the radius removes a mechanism, the radius grows by half, up to ``max_radius``.

The braced lattice is checked afresh (:func:`~.analysis.mechanisms.find_mechanisms`); a mechanism that remains (a
numerically weak brace) starts another round, at most ``rounds``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from warp_lattice.analysis.mechanisms import find_mechanisms
from warp_lattice.lattice import Lattice

REASONS = {
    "all_joined": "every pair of its moving nodes within reach is a strut already: a frame flat or straight there "
                  "flexes out of its plane or line, and no strut between its own nodes stiffens that",
    "none_independent": "no strut between nodes within reach removes it (each lies in the span of the struts there)",
    "outside": "the struts that would remove it leave the envelope",
    "weak": "the braces that should remove it are too weak to count at the check's tolerance",
}
"""Why mechanisms are left after bracing: the report's ``unbraced_reason`` and the summary's words."""

RADIUS = 1.5
MAX_RADIUS = 4.0
EQUAL_TOL = 0.05
INDEPENDENT_TOL = 1e-6
EXIT_TOL = 0.02
ROUNDS = 3


@dataclass(frozen=True)
class Bracing:
    """A lattice, braced, and what was done to it."""

    lattice: Lattice
    """The lattice with the added struts (appended after the original ones)."""
    added: np.ndarray
    """(K, 2) int32 node pairs of the added struts, in the order chosen."""
    lengths: np.ndarray
    """(K,) their lengths, scene units."""
    projections: np.ndarray
    """(K,) |U^T r| / |r| of each when chosen: positive, so each removed one mechanism."""
    before: dict
    """:meth:`~.analysis.mechanisms.Mechanisms.summary` of the lattice as given..."""
    after: dict
    """...and of the braced one."""
    over_band: list[int] = field(default_factory=list)
    """Nodes the bracing took past ``valence_max`` (no strut within the band removed their mechanism)."""
    unbraced: int = 0
    """Mechanisms left (none removed by a candidate within ``max_radius``, or a brace too weak to count)..."""
    unbraced_reason: str | None = None
    """...and why (:data:`REASONS`), None when none is left."""
    radius: float = 0.0
    """The largest candidate radius used, in mean strut lengths."""
    seconds: float = 0.0

    def as_dict(self, mean_length: float | None = None) -> dict:
        """JSON-ready (the report's ``bracing``)."""
        s = mean_length or 1.0
        return {"rank_before": self.before["rank"], "rank_after": self.after["rank"], "needed": self.after["needed"],
                "mechanisms_before": self.before["mechanisms"], "mechanisms_after": self.after["mechanisms"],
                "rigid": self.after["mechanisms"] == 0 and self.after["exact"], "added": len(self.added),
                "struts": self.added.tolist(), "lengths": self.lengths.tolist(),
                "lengths_rel": (self.lengths / s).tolist(), "projections": self.projections.tolist(),
                "over_band": self.over_band, "unbraced": self.unbraced, "unbraced_reason": self.unbraced_reason,
                "radius": self.radius,
                "method": self.before["method"], "tolerance": self.before["tolerance"],
                "check_before": self.before, "check_after": self.after, "seconds": self.seconds}


def brace(lattice: Lattice, *, valence_max: int = 12, radius: float = RADIUS, max_radius: float = MAX_RADIUS,
          equal_tol: float = EQUAL_TOL, exit_tol: float = EXIT_TOL, method: str = "auto", rounds: int = ROUNDS,
          device: str = "cpu") -> Bracing:
    """Brace ``lattice`` (module docstring); its envelope, if any, keeps the new struts inside."""
    t0 = time.perf_counter()
    mech = find_mechanisms(lattice, method=method)
    before = mech.summary(lattice.n_nodes)
    mean = float(lattice.lengths().mean()) if lattice.n_edges else _spacing(lattice.positions)
    current, added, proj, over, used_radius, why = lattice, [], [], set(), 0.0, None
    for _ in range(rounds):
        if mech.count == 0:
            break
        new, scores, hot, r_used, left, why = _greedy(current, mech.basis, mean, valence_max, radius, max_radius,
                                                      equal_tol, exit_tol, device)
        used_radius = max(used_radius, r_used)
        added += new
        proj += scores
        over |= hot
        current = Lattice(current.positions, np.vstack([current.edges, np.asarray(new, np.int32).reshape(-1, 2)]),
                          current.envelope)
        mech = find_mechanisms(current, method=method)
        if left:
            break
    pairs = np.asarray(added, dtype=np.int32).reshape(-1, 2)
    p = lattice.positions
    lengths = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1) if len(pairs) else np.zeros(0)
    return Bracing(current, pairs, lengths, np.asarray(proj, dtype=np.float64), before,
                   mech.summary(lattice.n_nodes) if added else before, sorted(int(i) for i in over), mech.count,
                   (why or "weak") if mech.count else None, used_radius, time.perf_counter() - t0)


def brace_state(lattice: Lattice, params, device: str = "cpu") -> tuple[dict, Lattice | None]:
    """A run's final lattice braced as ``params.structure`` says: (the report's ``bracing``, the braced lattice), or
    with ``brace = false`` (the mechanisms counted, None)."""
    from warp_lattice.analysis.basic import basic_measurements

    st = params.structure
    if not st.brace:
        check = find_mechanisms(lattice, method=st.rigidity_method).summary(lattice.n_nodes)
        return {"braced": False, "rank_before": check["rank"], "needed": check["needed"],
                "mechanisms_before": check["mechanisms"], "rigid": check["mechanisms"] == 0 and check["exact"],
                "added": 0, "check_before": check}, None
    b = brace(lattice, valence_max=params.controller.valence_max, radius=st.brace_radius,
              max_radius=st.brace_max_radius, exit_tol=st.brace_exit, method=st.rigidity_method, device=device)
    mean = float(lattice.lengths().mean()) if lattice.n_edges else None
    return {"braced": True, **b.as_dict(mean), "lattice": basic_measurements(b.lattice)}, b.lattice


def _spacing(p: np.ndarray) -> float:
    if len(p) < 2:
        return 1.0
    d, _ = cKDTree(p).query(p, k=2)
    return float(max(d[:, 1].mean(), 1e-300))


def _greedy(lattice: Lattice, basis: np.ndarray, mean: float, valence_max: int, radius: float, max_radius: float,
            equal_tol: float, exit_tol: float, device: str):
    """(added pairs, their projections, nodes over the band, the radius used, mechanisms left, why (a key of
    :data:`REASONS`, None when none is left)) for one basis."""
    p, n = lattice.positions, lattice.n_nodes
    u = basis.reshape(n, 3, -1)
    valence = lattice.valence().copy()
    joined = set((lattice.edges[:, 0].astype(np.int64) * n + lattice.edges[:, 1]).tolist())
    tree = cKDTree(p)
    envelope = lattice.envelope if lattice.envelope is not None and not lattice.envelope.convex else None
    added, scores, over = [], [], set()
    rad, why = radius, None
    while u.shape[2] > 0:
        pairs, dist, c = _candidates(p, u, tree, joined, rad * mean)
        inside = np.zeros(len(pairs), np.int8)  # 0 not tested, 1 inside, -1 leaves the envelope
        why = "all_joined" if not len(pairs) else None
        while u.shape[2] > 0 and len(pairs):
            score = np.linalg.norm(c, axis=1) / np.sqrt(2.0)
            ranked = _ranked(pairs, dist, score, valence, valence_max, equal_tol)
            if ranked is None:
                why = "outside" if (inside < 0).any() else "none_independent"
                break
            if envelope is not None:
                untested = ranked[inside[ranked] == 0][:256]
                if len(untested):
                    inside[untested] = np.where(_inside(p, pairs[untested], envelope, exit_tol * mean, device), 1, -1)
                    c[untested[inside[untested] < 0]] = 0.0
                ranked = ranked[inside[ranked] > 0]
                if not len(ranked):
                    continue
            pick = int(ranked[0])
            i, j = (int(v) for v in pairs[pick])
            added.append((i, j))
            scores.append(float(score[pick]))
            joined.add(i * n + j)
            valence[[i, j]] += 1
            over |= {k for k in (i, j) if valence[k] > valence_max}
            q = _complement_of(c[pick])
            u, c = u @ q, c @ q
            c[pick] = 0.0
        if u.shape[2] == 0 or rad >= max_radius:
            break
        rad = min(rad * 1.5, max_radius)
    return added, scores, over, rad, int(u.shape[2]), (why if u.shape[2] else None)


def _candidates(p: np.ndarray, u: np.ndarray, tree: cKDTree, joined: set, r: float):
    """Pairs (i < j) within ``r``, not joined, one end moving: pairs, lengths and projections (K, m) of their rows."""
    n = len(p)
    motion = np.linalg.norm(u.reshape(n, -1), axis=1)
    moving = np.flatnonzero(motion > 1e-6 * max(float(motion.max()), 1e-300))
    near = tree.query_ball_point(p[moving], r)
    a = np.repeat(moving, [len(x) for x in near])
    b = np.concatenate([np.asarray(x, dtype=np.int64) for x in near]) if len(near) else np.zeros(0, np.int64)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = np.unique(lo[lo != hi] * n + hi[lo != hi])
    if joined:
        key = key[~np.isin(key, np.fromiter(joined, dtype=np.int64, count=len(joined)))]
    pairs = np.stack([key // n, key % n], axis=1)
    d = p[pairs[:, 0]] - p[pairs[:, 1]]
    dist = np.linalg.norm(d, axis=1)
    ok = dist > 0
    pairs, d, dist = pairs[ok], d[ok], dist[ok]
    c = np.einsum("ka,kam->km", d / dist[:, None], u[pairs[:, 0]] - u[pairs[:, 1]])
    return pairs, dist, c


def _ranked(pairs, dist, score, valence, valence_max, equal_tol):
    """Indices of the candidates within ``equal_tol`` of the best projection, shortest first; None when none
    removes a mechanism. Those within the valence band first: the others only when none of them removes one."""
    in_band = (valence[pairs[:, 0]] < valence_max) & (valence[pairs[:, 1]] < valence_max)
    for allowed in (in_band, np.ones(len(pairs), bool)):
        s = np.where(allowed, score, 0.0)
        best = float(s.max()) if len(s) else 0.0
        if best > INDEPENDENT_TOL:
            tied = np.flatnonzero(s >= (1.0 - equal_tol) * best)
            return tied[np.lexsort((pairs[tied, 1], pairs[tied, 0], dist[tied]))]
    return None


def _complement_of(c: np.ndarray) -> np.ndarray:
    """(m, m-1) orthonormal basis of the complement of ``c`` (a Householder reflection's last m - 1 columns)."""
    m = len(c)
    v = c / np.linalg.norm(c)
    w = v.copy()
    w[0] += 1.0 if v[0] >= 0 else -1.0
    h = np.eye(m) - 2.0 * np.outer(w, w) / (w @ w)
    return h[:, 1:]


def _inside(p: np.ndarray, pairs: np.ndarray, envelope, tolerance: float, device: str) -> np.ndarray:
    """(K,) bool: whether each segment stays inside the envelope up to ``tolerance`` (33 points, ends included)."""
    w = np.linspace(0.0, 1.0, 33)[None, :, None]
    a, b = p[pairs[:, 0]][:, None, :], p[pairs[:, 1]][:, None, :]
    depth = envelope.signed_distance((a + w * (b - a)).reshape(-1, 3), device).reshape(len(pairs), -1)
    return depth.max(axis=1) <= tolerance
