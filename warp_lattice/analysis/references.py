"""Engineered reference lattices (thesis section 4): FCC (octet), HCP and SCP cut by a cube.

Nodes are the points of a lattice of nearest-neighbour distance ``d`` that fit the cube; struts
join every pair of nodes at most ``d * (1 + 1e-6)`` apart (the nearest neighbours).

What "fits the cube" means
--------------------------
The cube is ``[-side/2, side/2]^3`` (the frame of ``primitive_envelope("box", side)``, which is
attached to the result). Two conventions, the ``fit`` argument:

* ``"span"`` (default): node centres lie in the closed cube itself, as the generated lattices'
  nodes do (they stop on the envelope's surface). With ``per_side = p`` nodes along the cube's x
  edge the edge is divided into ``p - 1`` steps: ``scp --side 1000 --per-side 3`` is the 3x3x3
  grid, spacing 500, corners on the cube's corners (27 nodes, 54 struts, average valence 4).
* ``"spheres"``: nodes are the centres of spheres of diameter ``d`` inside the cube, i.e. the
  centres lie in ``[-side/2 + d/2, side/2 - d/2]^3``; ``p`` spheres touch along the x edge. This is
  Appendix I.1's packing problem: in a cube of side ``6 d``, SCP holds 216 spheres and FCC,
  stacked "layer by layer", 231.

Both are the same packing problem (centres in a box of side ``W``: ``side`` or ``side - d``), so
counts agree between them at equal ``W / d``: SCP of 6 per side in span fit (216 nodes) and the
FCC with the same ``d`` (231 nodes) is the thesis's threshold pair, too.

The lattice is anchored at the lower corner of the centre box: the bottom layer lies on the
floor and its first row along the x edge, so ``per_side`` counts the nodes of that row. Slack
that the layer and row spacings leave is at the +x, +y, +z sides.

``target_nodes`` instead searches all spacings, not only those with a whole number of steps
along the x edge: the largest lattice with at most that many nodes, at the largest spacing that
gives its count (so it touches a far face). SCP is then always a p x p x p grid; FCC and HCP
find counts between those of consecutive ``per_side`` (1000-cube: per_side 4, 5, 6 give 53,
108, 231 FCC nodes; target 216 gives 210).

Orientations (``layering``)
---------------------------
* SCP: the cubic grid along the cube's edges, edge step ``d``.
* HCP: close-packed (hexagonal) layers parallel to the floor, rows along x, stacked ABAB,
  layers ``d * sqrt(2/3)`` apart.
* FCC is the same graph (the octet truss) in any orientation, but the cube cuts it differently:

  - ``"close_packed"`` (default): close-packed layers parallel to the floor stacked ABC. This is
    the orientation that gives the thesis's 231 in the ``6 d`` cube (7 layers of 33; HCP gives
    231 too). The thesis's 231 needs it: the two cubic orientations give more.
  - ``"square"``: square {100} layers parallel to the floor with rows along the cube's edges,
    each layer offset by ``(d/2, d/2)`` and ``d / sqrt(2)`` above the last (the "square on square
    offset" space frame); 244 spheres in the ``6 d`` cube.
  - ``"cubic"``: the conventional cubic cell (side ``sqrt(2) d``) along the cube's edges; the x
    edge row has step ``sqrt(2) d``; 256 spheres in the ``6 d`` cube.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from warp_lattice.errors import CapacityError, ParamError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import primitive_envelope

MAX_REFERENCE_NODES = 20_000_000
"""Nodes a reference lattice may have: it is built on the host (positions, a k-d tree, ~6 struts a node:
about 1 KiB a node at the peak)."""

KINDS = ("fcc", "hcp", "scp")
FCC_LAYERINGS = ("close_packed", "square", "cubic")
FITS = ("span", "spheres")
NEIGHBOUR_TOLERANCE = 1e-6
"""Struts join node pairs at most ``d * (1 + NEIGHBOUR_TOLERANCE)`` apart."""

_S3 = math.sqrt(3.0)


def _cell(kind: str, layering: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Lattice basis (3, 3) rows, motif offsets (M, 3) and x-edge step, all for ``d = 1``."""
    if kind == "scp":
        return np.eye(3), np.zeros((1, 3)), 1.0
    hex_a1, hex_a2 = [1.0, 0.0, 0.0], [0.5, _S3 / 2, 0.0]
    h = math.sqrt(2.0 / 3.0)  # close-packed layer spacing
    b_shift = [0.5, _S3 / 6, h]  # layer B above layer A
    if kind == "hcp":
        return np.array([hex_a1, hex_a2, [0.0, 0.0, 2 * h]]), np.array([[0.0, 0.0, 0.0], b_shift]), 1.0
    if layering == "close_packed":
        return np.array([hex_a1, hex_a2, b_shift]), np.zeros((1, 3)), 1.0
    if layering == "square":
        return np.array([[1.0, 0, 0], [0, 1.0, 0], [0.5, 0.5, math.sqrt(0.5)]]), np.zeros((1, 3)), 1.0
    a = math.sqrt(0.5)  # half the conventional cell side sqrt(2)
    return np.array([[a, a, 0], [a, 0, a], [0, a, a]]), np.zeros((1, 3)), 2 * a


def _check(kind: str, layering: str | None, fit: str) -> str | None:
    if kind not in KINDS:
        raise ParamError(f"unknown reference lattice {kind!r} (choose from {', '.join(KINDS)})")
    if fit not in FITS:
        raise ParamError(f"unknown fit {fit!r} (choose from {', '.join(FITS)})")
    if layering is None:
        return "close_packed" if kind == "fcc" else None
    if kind != "fcc":
        raise ParamError(f"layering applies to fcc only, not {kind}")
    if layering not in FCC_LAYERINGS:
        raise ParamError(f"unknown fcc layering {layering!r} (choose from {', '.join(FCC_LAYERINGS)})")
    return layering


def neighbour_distance(kind: str, side: float, per_side: int, fit: str = "span", layering: str | None = None) -> float:
    """The nearest-neighbour distance ``d`` (scene units) of ``per_side`` nodes along the x edge.

    The x-edge row has step ``c * d`` (``c = sqrt(2)`` for fcc ``"cubic"``, else 1) and spans the
    centre box: ``(per_side - 1) * c * d = W`` with ``W = side`` (span) or ``side - d`` (spheres).
    """
    layering = _check(kind, layering, fit)
    c = _cell(kind, layering)[2]
    if fit == "span":
        if per_side < 2:
            raise ParamError(f"per_side must be at least 2 with fit 'span' (got {per_side})")
        return side / ((per_side - 1) * c)
    if per_side < 1:
        raise ParamError(f"per_side must be at least 1 (got {per_side})")
    return side / ((per_side - 1) * c + 1.0)


def lattice_points(kind: str, box: float, d: float, layering: str | None = None) -> np.ndarray:
    """(N, 3) float64: the points of the anchored lattice of spacing ``d`` inside ``[0, box]^3``.

    Points within ``1e-9 * max(box, d)`` outside the box count as inside (rounding). Generated one
    layer index at a time, so memory stays proportional to N.
    """
    layering = _check(kind, layering, "span")
    basis, motif, _ = _cell(kind, layering)
    basis, motif = basis * d, motif * d
    tol = 1e-9 * max(box, d)
    corners = np.array([[x, y, z] for x in (0, box) for y in (0, box) for z in (0, box)], float)
    frac = np.linalg.solve(basis.T, (corners[:, None, :] - motif[None, :, :]).reshape(-1, 3).T).T
    lo, hi = np.floor(frac.min(axis=0)) - 1, np.ceil(frac.max(axis=0)) + 1
    n1, n2 = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    plane = n1.ravel()[:, None] * basis[0] + n2.ravel()[:, None] * basis[1]
    out = []
    for k in np.arange(lo[2], hi[2] + 1):
        for m in motif:
            p = plane + k * basis[2] + m
            keep = np.all((p >= -tol) & (p <= box + tol), axis=1)
            if keep.any():
                out.append(p[keep])
    if not out:
        return np.zeros((0, 3))
    pts = np.concatenate(out)
    return pts[np.lexsort((pts[:, 0], pts[:, 1], pts[:, 2]))]


def nearest_neighbour_struts(positions: np.ndarray, d: float) -> np.ndarray:
    """(E, 2) int32, i < j, lexicographically sorted: node pairs at most ``d * (1 + 1e-6)`` apart."""
    if len(positions) < 2:
        return np.zeros((0, 2), np.int32)
    pairs = cKDTree(positions).query_pairs(d * (1 + NEIGHBOUR_TOLERANCE), output_type="ndarray")
    pairs = np.sort(pairs, axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))].astype(np.int32)


def _build(kind: str, side: float, d: float, fit: str, layering: str | None) -> np.ndarray:
    margin = d / 2 if fit == "spheres" else 0.0
    return lattice_points(kind, side - 2 * margin, d, layering) + (margin - side / 2)


def spacing_for_nodes(kind: str, side: float, target_nodes: int, *, fit: str = "span",
                      layering: str | None = None) -> float:
    """The spacing ``d`` of the largest lattice of ``kind`` with at most ``target_nodes`` nodes in the cube.

    With the anchoring fixed, the node count only grows as ``d`` shrinks (the centre box holds
    ``t = W / d`` unit cells' worth of lattice), and it jumps where the box's far faces reach new
    lattice points: at ``t`` equal to a coordinate ``max(x, y, z)`` of a point of the unit
    lattice. Among those jumps this takes the largest count not above ``target_nodes`` and the
    largest ``d`` giving it, so the lattice touches a far face of the box.
    """
    layering = _check(kind, layering, fit)
    if target_nodes < 1:
        raise ParamError(f"target_nodes must be at least 1 (got {target_nodes})")
    basis, motif, _ = _cell(kind, layering)
    per_volume = len(motif) / abs(np.linalg.det(basis))  # nodes per d^3
    reach = 1.2 * (target_nodes / per_volume) ** (1 / 3) + 2.0
    while True:  # unit-lattice points of the box [0, reach]^3, enough to pass target_nodes
        m = np.sort(lattice_points(kind, reach, 1.0, layering).max(axis=1))
        if np.searchsorted(m, reach * (1 - 1e-6), side="right") > target_nodes:
            break
        reach *= 2
    jumps = np.unique(m)
    counts = np.searchsorted(m, jumps * (1 + 1e-9) + 1e-12, side="right")
    for t in jumps[counts <= target_nodes][::-1]:
        if t <= 1e-12:
            if fit == "span":
                raise ParamError(f"a {kind} lattice spanning the cube has at least {counts[1]} nodes")
            return float(side)
        d = float(side / t if fit == "span" else side / (t + 1.0))
        if len(_build(kind, side, d, fit, layering)) <= target_nodes:  # rounding guard
            return d
    raise ParamError(f"no {kind} lattice with at most {target_nodes} nodes fits")  # pragma: no cover


def reference_lattice(
    kind: str,
    side: float,
    per_side: int | None = None,
    target_nodes: int | None = None,
    *,
    fit: str = "span",
    layering: str | None = None,
    envelope: bool = True,
) -> Lattice:
    """An FCC, HCP or SCP lattice that fits the cube of ``side`` (see the module docstring).

    Args:
        kind: ``"fcc"``, ``"hcp"`` or ``"scp"``.
        side: cube side, scene units (thesis: 1000).
        per_side: nodes along the cube's x edge (>= 2 for span fit, >= 1 for spheres fit); the
            spacing is :func:`neighbour_distance`.
        target_nodes: instead of ``per_side``: the largest lattice of this kind with at most this
            many nodes, at the largest spacing giving that count (:func:`spacing_for_nodes`).
        fit: ``"span"`` or ``"spheres"``.
        layering: fcc orientation: ``"close_packed"`` (default), ``"square"`` or ``"cubic"``.
        envelope: attach ``primitive_envelope("box", side)``.

    Returns:
        A :class:`Lattice`: positions (N, 3) float64 in ``[-side/2, side/2]^3``, struts between
        nearest neighbours, all of length ``d`` (deviation 0 up to rounding).
    """
    if isinstance(side, bool) or not (isinstance(side, (int, float)) and math.isfinite(side) and side > 0):
        raise ParamError(f"side must be a positive number (got {side!r})")
    if (per_side is None) == (target_nodes is None):
        raise ParamError("give exactly one of per_side and target_nodes")
    if target_nodes is not None:
        if int(target_nodes) > MAX_REFERENCE_NODES:
            raise CapacityError(f"a reference lattice of {int(target_nodes):,} nodes is over the "
                                f"{MAX_REFERENCE_NODES:,} one may have (it is built on the host)")
        d = spacing_for_nodes(kind, float(side), int(target_nodes), fit=fit, layering=layering)
    else:
        d = neighbour_distance(kind, float(side), int(per_side), fit, layering)
        basis, motif, _ = _cell(kind, _check(kind, layering, fit))
        box = side - d if fit == "spheres" else side  # the box the nodes' centres fill
        estimate = len(motif) / abs(np.linalg.det(basis)) * (box / d) ** 3  # nodes per d^3 times that box
        if estimate > MAX_REFERENCE_NODES:
            raise CapacityError(f"an {kind.upper()} reference of {int(per_side):,} nodes per side has about "
                                f"{estimate:,.0f} nodes, over the {MAX_REFERENCE_NODES:,} one may have (it is built "
                                "on the host)")
    pts = _build(kind, float(side), d, fit, layering)
    env = primitive_envelope("box", float(side)) if envelope else None
    return Lattice(pts, nearest_neighbour_struts(pts, d), env)


def perturbed(lattice: Lattice, jitter: float = 0.05, seed: int = 1) -> Lattice:
    """``lattice`` with every node moved by a Gaussian of ``jitter`` times its median strut length per axis: generic
    positions (no two struts parallel, no accidental flexibility), as test and benchmark lattices need."""
    rng = np.random.default_rng(seed)
    d = float(np.median(lattice.lengths()))
    return Lattice(lattice.positions + rng.normal(scale=jitter * d, size=lattice.positions.shape), lattice.edges,
                   lattice.envelope)


def with_planted_mechanisms(base: Lattice, count: int, seed: int = 0) -> tuple[Lattice, list[int]]:
    """``base`` with ``count`` of its highest-valence nodes, no two neighbours, stripped to 2 struts (one mechanism
    each: the node swings about the line through its two partners). Returns the lattice and the stripped nodes."""
    e = base.edges
    rng = np.random.default_rng(seed)
    val = base.valence()
    chosen: list[int] = []
    blocked: set[int] = set()
    for c in rng.permutation(np.flatnonzero(val == val.max())):
        if len(chosen) == count:
            break
        nb = set(e[e[:, 0] == c, 1].tolist()) | set(e[e[:, 1] == c, 0].tolist())
        if int(c) in blocked or nb & set(chosen):
            continue
        chosen.append(int(c))
        blocked |= nb | {int(c)}
    keep = np.ones(len(e), bool)
    for c in chosen:
        keep[np.flatnonzero((e[:, 0] == c) | (e[:, 1] == c))[2:]] = False
    return Lattice(base.positions, e[keep], base.envelope), chosen
