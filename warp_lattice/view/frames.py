"""What the browser draws of one lattice: normalised segments, strut colours, the subset beyond a budget.

Pure numpy (no viser): a :class:`Frame` is what the view shows at one moment, :func:`draw_arrays` turns it into
the arrays the scene takes. Coordinates are moved so the envelope's box is centred at the origin and scaled to a
unit diagonal, which keeps the camera and the point sizes the same for any scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NODE_BUDGET = 100_000
"""Nodes drawn at most; beyond it a fixed subset is drawn (and the panel says so)."""
STRUT_BUDGET = 700_000
"""Struts drawn at most (100,000 nodes of average valence 12 have about 600,000)."""


@dataclass
class Frame:
    """The lattice at one moment, with what the panel shows about it.

    ``edges_iteration`` is the iteration whose struts ``edges`` are (a live run refreshes its struts less often
    than its positions when they cost more than the run allows the view); ``info`` holds the panel's numbers.
    """

    positions: np.ndarray
    edges: np.ndarray
    iteration: int | None = None
    edges_iteration: int | None = None
    pad_height: float | None = None
    inset: float = 0.0
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Normaliser:
    """Scene units -> view units: centre of the box at the origin, the box's diagonal 1."""

    centre: np.ndarray
    scale: float

    @classmethod
    def of_box(cls, lo, hi) -> Normaliser:
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        diagonal = float(np.linalg.norm(hi - lo))
        return cls((lo + hi) / 2.0, 1.0 / diagonal if diagonal > 0 else 1.0)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return ((np.asarray(points, np.float64) - self.centre) * self.scale).astype(np.float32)


def node_subset(n: int, budget: int = NODE_BUDGET) -> np.ndarray | None:
    """Indices of the nodes drawn when ``n`` exceeds ``budget`` (a fixed, spread subset), else None (all)."""
    if n <= budget:
        return None
    return np.sort(np.random.default_rng(0).choice(n, budget, replace=False))


def strut_subset(edges: np.ndarray, budget: int = STRUT_BUDGET) -> np.ndarray:
    """The struts drawn: all within ``budget``, else the ``budget`` pairs of smallest hash (a pair's hash does not
    depend on the frame or the order of the struts, so a subset does not flicker from one frame to the next)."""
    if len(edges) <= budget:
        return edges
    e = edges.astype(np.uint64)
    h = (e[:, 0] * np.uint64(2654435761) ^ e[:, 1] * np.uint64(40503)) % np.uint64(4294967291)
    kth = np.partition(h, budget - 1)[budget - 1]
    return edges[h <= kth][:budget]


PALETTE_LEVELS = 511
"""Deviation levels of the palette (from full blue through green to full red): a lookup, within 2 of 255 of
the exact colour."""


def _palette() -> np.ndarray:
    from warp_lattice.record.usd import deviation_colors

    r = np.linspace(-1.0, 1.0, PALETTE_LEVELS)  # lengths 1 + r (mean 1) at span 1: relative deviations r
    return (np.clip(deviation_colors(1.0 + r, span=1.0), 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


_PALETTE = None


def strut_colors(lengths: np.ndarray, span: float = 0.1) -> np.ndarray:
    """(E, 3) uint8: the repository's deviation colours (``record.usd.deviation_colors``: green at the mean length,
    blue shorter, red longer, full at ``span``), by a palette lookup."""
    global _PALETTE
    if _PALETTE is None:
        _PALETTE = _palette()
    lengths = np.asarray(lengths, np.float32)
    if len(lengths) == 0:
        return np.zeros((0, 3), np.uint8)
    mean = float(lengths.mean())
    r = (lengths - mean) * np.float32(1.0 / (span * mean) if mean > 0 else 1.0)
    index = np.rint((np.clip(r, -1.0, 1.0) + 1.0) * ((PALETTE_LEVELS - 1) / 2.0)).astype(np.intp)
    return _PALETTE[index]


@dataclass(frozen=True)
class DrawArrays:
    """What the scene takes: node points (M, 3), segments (S, 2, 3), their colours (S, 2, 3) uint8, and counts."""

    points: np.ndarray
    segments: np.ndarray
    colors: np.ndarray
    nodes_total: int
    struts_total: int

    @property
    def subset(self) -> bool:
        return len(self.points) < self.nodes_total or len(self.segments) < self.struts_total

    def caption(self) -> str:
        """The panel's line about what is drawn (and that it is a subset, if it is)."""
        return drawn_caption(len(self.points), self.nodes_total, len(self.segments), self.struts_total)


def drawn_caption(nodes: int, nodes_total: int, struts: int, struts_total: int) -> str:
    """The panel's line about what is drawn, and that it is a subset where it is."""
    if nodes < nodes_total or struts < struts_total:
        return f"subset drawn: {nodes:,} of {nodes_total:,} nodes, {struts:,} of {struts_total:,} struts"
    return f"{nodes:,} nodes, {struts:,} struts"


def node_points(view: np.ndarray, node_budget: int = NODE_BUDGET) -> np.ndarray:
    """The nodes drawn of ``view`` (N, 3), the positions in view units: a fixed subset beyond ``node_budget``."""
    nodes = node_subset(len(view), node_budget)
    return view if nodes is None else view[nodes]


def strut_arrays(edges: np.ndarray, view: np.ndarray, strut_budget: int = STRUT_BUDGET) -> tuple[np.ndarray,
                                                                                              np.ndarray, int]:
    """The struts ``edges`` between the positions ``view`` (N, 3, view units) as segments (S, 2, 3) and their
    colours (S, 2, 3) uint8, within ``strut_budget``, and how many struts there are. The colours come from the
    lengths of all the struts (the view's scale is uniform: the relative deviations are the scene's; a subset keeps
    the colours of the whole)."""
    edges = np.asarray(edges).reshape(-1, 2)
    if len(edges) and int(edges.max()) >= len(view):  # struts of an older frame with more nodes: none drawn
        edges = edges[:0]
    ends = np.take(view, edges, axis=0)  # (E, 2, 3); a take is several times faster than view[edges]
    d = np.subtract(ends[:, 0], ends[:, 1])
    colors = strut_colors(np.sqrt(np.einsum("ij,ij->i", d, d)))
    if len(edges) > strut_budget:
        shown = strut_subset(edges, strut_budget)
        keep = np.isin(edges[:, 0].astype(np.int64) * len(view) + edges[:, 1],
                       shown[:, 0].astype(np.int64) * len(view) + shown[:, 1])
        ends, colors = ends[keep], colors[keep]
    pair = np.empty((len(colors), 2, 3), np.uint8)
    pair[:, 0] = pair[:, 1] = colors
    return ends, pair, len(edges)


def draw_arrays(frame: Frame, norm: Normaliser, node_budget: int = NODE_BUDGET,
                strut_budget: int = STRUT_BUDGET) -> DrawArrays:
    """The frame's nodes and struts in view units, within the budgets (:func:`node_points`, :func:`strut_arrays`)."""
    view = norm(np.asarray(frame.positions).reshape(-1, 3))
    segments, colors, struts_total = strut_arrays(frame.edges, view, strut_budget)
    return DrawArrays(node_points(view, node_budget), segments, colors, len(view), struts_total)


def inset_vertices(vertices: np.ndarray, faces: np.ndarray, inset: float) -> np.ndarray:
    """The envelope's vertices moved ``inset`` inwards along their normals: a picture of the contracted envelope
    (the run's own inset is a distance from every side; this shows its depth, not its exact corners)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    tri = v[f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # outward for a consistent winding
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, f[:, k], normals)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    unit = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)
    return v - inset * unit
