"""Does the lattice fill its envelope and stay inside it?

Every length is measured in s, the lattice's mean strut length (the node spacing where there are no struts):

- ``coverage``: share of points uniform on the envelope's surface with a node within ``coverage_radius`` s;
- ``void``: the 99th percentile of the distance from points uniform in the envelope's volume to the nearest
  node (a hole in the lattice shows as a large void);
- ``top_gap``: the top of the envelope minus the top of the lattice along Z (the pad's axis);
- ``nodes_outside`` and ``node_exit``: nodes farther than ``OUTSIDE_TOLERANCE`` s outside the surface, and the
  farthest;
- ``struts_outside`` and ``strut_exit``: struts with a point farther than ``OUTSIDE_TOLERANCE`` s outside, and
  the deepest such point (each strut near the surface sampled at ``strut_samples`` points; a strut shorter than
  an end's depth inside cannot leave);
- ``on_surface``: share of nodes within ``SURFACE_BAND`` s of the surface.

:func:`fill_verdict` compares them with the thresholds of :class:`~warp_lattice.scene.params.FillParams`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from warp_lattice.analysis.considerations import sample_surface
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import Envelope

OUTSIDE_TOLERANCE = 0.01
"""Depth outside the surface (in s) below which a node or strut point counts as on it (float32 positions)."""
SURFACE_BAND = 0.05
"""Distance to the surface (in s) within which a node counts as on the surface."""
PARALLEL_QUERY_NODES = 20_000
"""Nodes from which the nearest-node queries run on every core (the same distances either way; below it a query
of the sample points costs less than starting the threads: a 410-world batch's 2,465 fill measures spent 6.7 s of
their 14.7 s starting and joining 9,860 threads on 2 cores)."""


def length_scale(springs: int, mean_length: float, nodes: int, envelope: Envelope) -> float:
    """s, the length the fill measures are in: the mean strut length, or the node spacing where there are no
    struts (the envelope's scale over the cube root of the nodes)."""
    return float(mean_length) if springs else envelope.scale / nodes ** (1.0 / 3.0)


def interior_samples(envelope: Envelope, count: int, seed: int = 0, device="cpu") -> np.ndarray:
    """(count, 3) float64 points uniform in the envelope's volume (rejection in the bounding box, seeded)."""
    lo, hi = envelope.bounds
    rng = np.random.default_rng(seed)
    fill = max(envelope.volume / float(np.prod(hi - lo)), 1e-3)
    out, have = [], 0
    for _ in range(64):
        pts = lo + rng.random((int(1.3 * (count - have) / fill) + 64, 3)) * (hi - lo)
        keep = pts[envelope.signed_distance(pts, device) < 0.0]
        out.append(keep)
        have += len(keep)
        if have >= count:
            break
    return np.concatenate(out)[:count]


def strut_exit_depths(positions: np.ndarray, edges: np.ndarray, envelope: Envelope, node_depth: np.ndarray,
                      samples: int = 33, device="cpu", lengths: np.ndarray | None = None) -> np.ndarray:
    """(E,) float64: how far each strut reaches outside the envelope (0 where it stays inside).

    ``node_depth``: (N,) signed distance of the nodes (negative inside). A strut no longer than the sum of its
    ends' depths inside lies in the two balls of those radii around them (every point of it is nearer one end than
    that end's depth), hence inside; the others are sampled at ``samples`` evenly spaced points, ends included, and
    their largest signed distance is taken. ``lengths``: the (E,) strut lengths where already computed.
    """
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    out = np.zeros(len(e))
    if len(e) == 0:
        return out
    length = np.linalg.norm(positions[e[:, 1]] - positions[e[:, 0]], axis=1) if lengths is None else lengths
    da, db = -node_depth[e[:, 0]], -node_depth[e[:, 1]]
    inside_ball = (da > 0.0) & (db > 0.0) & (da + db >= length)
    near = np.flatnonzero(~inside_ball)
    if len(near) == 0:
        return out
    w = np.linspace(0.0, 1.0, samples)
    a, b = positions[e[near, 0]], positions[e[near, 1]]
    for lo in range(0, len(near), 20000):
        k = near[lo:lo + 20000]
        ak, bk = a[lo:lo + 20000], b[lo:lo + 20000]
        pts = ak[:, None, :] + w[None, :, None] * (bk - ak)[:, None, :]
        sd = envelope.signed_distance(pts.reshape(-1, 3), device).reshape(len(k), samples)
        out[k] = np.maximum(sd.max(axis=1), 0.0)
    return out


@dataclass
class FillSamples:
    """The sample points of an envelope's fill measures, drawn once (seeded) and reused for every lattice in it."""

    envelope: Envelope
    surface: np.ndarray
    """(S, 3) float64 points uniform on the surface."""
    interior: np.ndarray
    """(I, 3) float64 points uniform in the volume."""

    @classmethod
    def draw(cls, envelope: Envelope, surface: int = 4000, interior: int = 8000, seed: int = 0,
             device="cpu") -> FillSamples:
        return cls(envelope, sample_surface(envelope, surface, seed), interior_samples(envelope, interior, seed + 1,
                                                                                      device))


def fill_measurements(lattice: Lattice, envelope: Envelope | None = None, *, coverage_radius: float = 0.75,
                      samples: FillSamples | None = None, strut_samples: int = 33, outside: bool = True,
                      seed: int = 0, device="cpu", distances: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """The fill measures of one lattice (see the module's docstring), JSON-ready; lengths in s.

    ``samples``: points drawn by :meth:`FillSamples.draw` (default: drawn here with ``seed``); ``outside`` False
    skips what needs the mesh (nodes and struts outside, nodes on the surface); ``distances``: the samples' surface
    and interior distances to their nearest node where already measured (the device's, all finite), else a k-d
    tree's.

    Returns ``available`` (False without an envelope or nodes, with ``reason``) and, in s: ``s`` (in scene units),
    ``coverage`` (a share), ``coverage_radius``, ``void``, ``void_max``, ``top_gap``, ``nodes_outside`` (a count),
    ``node_exit``, ``struts_outside`` (a count), ``strut_exit``, ``on_surface`` (a share), ``samples`` (surface,
    interior).
    """
    env = envelope if envelope is not None else lattice.envelope
    if env is None:
        return {"available": False, "reason": "no envelope"}
    n = lattice.n_nodes
    if n == 0:
        return {"available": False, "reason": "no nodes"}
    if samples is None or samples.envelope is not env:
        samples = FillSamples.draw(env, seed=seed, device=device)
    p = lattice.positions
    lengths = lattice.lengths() if lattice.n_edges else None
    s = length_scale(lattice.n_edges, lengths.mean() if lengths is not None else 0.0, n, env)
    if distances is not None:
        d_surface, d_interior = distances
        d_interior = d_interior if len(d_interior) else np.zeros(1)
    else:
        tree = cKDTree(p, balanced_tree=False, compact_nodes=False)  # (a faster build; the same nearest distances)
        workers = -1 if n >= PARALLEL_QUERY_NODES else 1
        d_surface, _ = tree.query(samples.surface, workers=workers)
        d_interior = tree.query(samples.interior, workers=workers)[0] if len(samples.interior) else np.zeros(1)
    top = float(env.bounds[1][2])
    out = {
        "available": True,
        "s": s,
        "coverage": float(np.mean(d_surface <= coverage_radius * s)),
        "coverage_radius": coverage_radius,
        "void": float(np.percentile(d_interior, 99.0)) / s,
        "void_max": float(d_interior.max()) / s,
        "top_gap": (top - float(p[:, 2].max())) / s,
        "samples": [len(samples.surface), len(samples.interior)],
    }
    if outside:
        depth = env.signed_distance(p, device)
        exits = strut_exit_depths(p, lattice.edges, env, depth, strut_samples, device, lengths)
        tol = OUTSIDE_TOLERANCE * s
        out.update(nodes_outside=int(np.count_nonzero(depth > tol)), node_exit=max(float(depth.max()), 0.0) / s,
                   struts_outside=int(np.count_nonzero(exits > tol)),
                   strut_exit=float(exits.max()) / s if len(exits) else 0.0,
                   on_surface=float(np.mean(np.abs(depth) <= SURFACE_BAND * s)))
    return out


class FillMeter:
    """The fill measures of one envelope under one set of ``[fill]`` parameters, its sample points drawn at the
    first use: what a run measures its states, its end and its controller's probe with."""

    def __init__(self, envelope: Envelope, params, device="cpu"):
        self.envelope, self.params, self.device = envelope, params, device
        self._samples: FillSamples | None = None

    @property
    def samples(self) -> FillSamples:
        """The sample points (drawn at the first use, seeded)."""
        if self._samples is None:
            self._samples = FillSamples.draw(self.envelope, self.params.surface_samples, self.params.interior_samples,
                                             device=self.device)
        return self._samples

    def measure(self, lattice: Lattice, outside: bool = True, distances=None) -> dict:
        """:func:`fill_measurements` of ``lattice`` (``outside`` False: without the nodes and struts outside;
        ``distances``: the samples' nearest-node distances, where measured)."""
        return fill_measurements(lattice, self.envelope, coverage_radius=self.params.coverage_radius,
                                 samples=self.samples, outside=outside, device=self.device, distances=distances)

    def fills(self, positions: np.ndarray, edges: np.ndarray) -> bool:
        """Whether a lattice covers the surface, leaves no void and reaches the top (the thresholds a refill can
        change: the controller's fill probe)."""
        return not fill_verdict(self.measure(Lattice(positions, edges, self.envelope), outside=False), self.params)


def fill_verdict(fill: dict, params) -> list[str]:
    """The reasons (one short phrase each) why ``fill`` fails the thresholds of ``params`` (a
    :class:`~warp_lattice.scene.params.FillParams`); empty when it passes."""
    if not fill.get("available"):
        return []
    why = []
    if fill["coverage"] < params.coverage_min:
        why.append(f"surface coverage {fill['coverage']:.3f} < {params.coverage_min:g}")
    if fill["void"] > params.void_max:
        why.append(f"interior void {fill['void']:.3f} s > {params.void_max:g} s")
    if fill["top_gap"] > params.top_gap_max:
        why.append(f"top gap {fill['top_gap']:.3f} s > {params.top_gap_max:g} s")
    if fill.get("nodes_outside"):
        why.append(f"{fill['nodes_outside']} nodes outside the envelope (up to {fill['node_exit']:.3f} s)")
    if fill.get("strut_exit", 0.0) > params.strut_exit_max:
        why.append(f"{fill['struts_outside']} struts leave the envelope, up to {fill['strut_exit']:.3f} s "
                   f"> {params.strut_exit_max:g} s")
    return why
