"""The solid lattice as the zero level of its signed distance, meshed by Warp's sparse marching cubes.

The field (``kernels/sdf.py``) is evaluated in batches by a Warp kernel on the device; a Lipschitz octree keeps only
the cells near the surface, so the cost grows with the solid's surface, not with the box's volume. The mesh is
watertight (adjacent cells share their vertices); capsules (struts) and balls (nodes) are the primitives. Fields
work in a frame whose origin is near the lattice's lower corner, so that float32 keeps the grid's resolution.
"""

from __future__ import annotations

import numpy as np

from warp_lattice.errors import SolidError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import Envelope
from warp_lattice.solid.options import SolidOptions

CAP_STEPS = 16.0
"""The field is exact within this many grid steps of the surface (and capped there)."""
GRID_SHIFT = 0.318
"""The grid is shifted by this fraction of a step off the box's corner, so that the flat faces of a box envelope (and
nodes on them) do not lie on grid planes, where zero values at grid nodes give zero-area triangles."""


def _warp():
    import warp as wp

    try:
        import warp.geometry  # noqa: F401  (warp-lang >= 1.18)
    except ImportError:
        raise SolidError(f"the signed-distance solid needs warp-lang >= 1.18 (installed: {wp.config.version}); "
                         "pip install -U warp-lang, or use --method boolean") from None
    wp.init()
    return wp


def _segments(lattice: Lattice, piece: float) -> tuple[np.ndarray, np.ndarray]:
    """The struts cut into pieces of at most ``piece`` (the capsules of the pieces make the strut's capsule)."""
    p = lattice.positions
    a, b = p[lattice.edges[:, 0]], p[lattice.edges[:, 1]]
    count = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / piece)).astype(np.int64)
    owner = np.repeat(np.arange(len(a)), count)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    t0, t1 = (k / count[owner])[:, None], ((k + 1) / count[owner])[:, None]
    d = (b - a)[owner]
    return a[owner] + t0 * d, a[owner] + t1 * d


class _Field:
    """A batched callable ``points -> values`` for sparse marching cubes, in the frame of ``origin``."""

    def __init__(self, origin: np.ndarray, envelope: Envelope | None, device):
        self.wp, self.device, self.origin = _warp(), device, np.asarray(origin, dtype=np.float64)
        self.mesh, self.reach = None, 0.0
        if envelope is not None:
            shifted = Envelope(vertices=envelope.vertices - self.origin, faces=envelope.faces, source=envelope.source)
            self.mesh = shifted.warp_mesh(device)
            self.reach = float(4 * np.linalg.norm(np.ptp(envelope.vertices, axis=0)) + 1.0)

    def array(self, points: np.ndarray):
        return self.wp.array((points - self.origin).astype(np.float32), dtype=self.wp.vec3, device=self.device)

    def grid(self, points: np.ndarray, radius: float):
        grid = self.wp.HashGrid(128, 128, 128, device=self.device)
        if len(points):
            grid.build(self.array(points), radius)
        return grid


class LatticeField(_Field):
    """The solid lattice's signed distance (struts, nodes; clipped and joined to the skin as ``options`` ask)."""

    def __init__(self, lattice: Lattice, options: SolidOptions, device="cpu"):
        step = options.grid_step
        self.cap = CAP_STEPS * step
        needs_envelope = options.clip or options.shell is not None
        super().__init__(lattice.positions.min(axis=0) - self.cap, lattice.envelope if needs_envelope else None,
                         device)
        lengths = lattice.lengths()
        piece = max(float(np.median(lengths)) if len(lengths) else step, 4 * step)
        a, b = _segments(lattice, piece)
        self.radius, self.ball = float(options.strut_radius), float(options.ball_radius)
        self.segment_query = self.cap + self.radius + 0.5 * piece
        self.node_query = self.cap + self.ball
        self.seg_a, self.seg_b, self.nodes = self.array(a), self.array(b), self.array(lattice.positions)
        self.seg_grid = self.grid((a + b) / 2, self.segment_query)
        self.node_grid = self.grid(lattice.positions, self.node_query)
        self.clip = int(needs_envelope)
        self.shell = float(options.shell or 0.0)

    def __call__(self, points):
        from warp_lattice.kernels import sdf

        wp = self.wp
        out = wp.empty(points.shape[0], dtype=wp.float32, device=self.device)
        wp.launch(sdf.lattice_sdf, points.shape[0],
                  inputs=[points, self.seg_grid.id, self.seg_a, self.seg_b, self.segment_query, self.radius,
                          self.node_grid.id, self.nodes, self.node_query, self.ball, self.cap,
                          self.mesh.id if self.mesh is not None else 0, self.reach, self.clip, self.shell],
                  outputs=[out], device=self.device)
        return out


class InsetField(_Field):
    """The envelope's signed distance plus ``thickness``: its zero level is the skin's inner surface."""

    def __init__(self, envelope: Envelope, thickness: float, device="cpu"):
        super().__init__(envelope.bounds[0], envelope, device)
        self.thickness = float(thickness)

    def __call__(self, points):
        from warp_lattice.kernels import sdf

        out = self.wp.empty(points.shape[0], dtype=self.wp.float32, device=self.device)
        self.wp.launch(sdf.envelope_inset, points.shape[0], inputs=[points, self.mesh.id, self.reach, self.thickness],
                       outputs=[out], device=self.device)
        return out


def extract(field: _Field, lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, faces (F, 3) int64) of ``field``'s zero level over the box [lo, hi] (grid step
    ``step``), by sparse marching cubes; faces wound outwards."""
    wp = field.wp
    import warp.geometry as wg

    lower = np.asarray(lo, dtype=np.float64) - field.origin - GRID_SHIFT * step
    counts = np.maximum(2, np.ceil((np.asarray(hi) - np.asarray(lo)) / step).astype(np.int64) + 2)
    upper = lower + (counts - 1) * step
    verts, indices = wg.sparse_marching_cubes(field, int(counts[0]), int(counts[1]), int(counts[2]),
                                              lower=wp.vec3(*lower.tolist()), upper=wp.vec3(*upper.tolist()),
                                              threshold=0.0, lipschitz_bound=1.0, device=field.device)
    v = verts.numpy().astype(np.float64) + field.origin
    f = indices.numpy().reshape(-1, 3).astype(np.int64)
    if len(f):
        t = v[f]
        if np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() < 0:
            f = f[:, ::-1].copy()
    return v, f


def sdf_lattice(lattice: Lattice, options: SolidOptions, device="cpu") -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of the zero level of the solid lattice's signed distance."""
    step = options.grid_step
    field = LatticeField(lattice, options, device)
    pad = max(options.strut_radius, options.ball_radius) + 2 * step
    lo, hi = lattice.positions.min(axis=0) - pad, lattice.positions.max(axis=0) + pad
    if field.mesh is not None:  # a skin reaches the envelope's surface, a clip nothing beyond it
        env_lo, env_hi = lattice.envelope.bounds
        lo, hi = (np.minimum(lo, env_lo - 2 * step), np.maximum(hi, env_hi + 2 * step)) if options.shell else \
            (np.maximum(lo, env_lo - 2 * step), np.minimum(hi, env_hi + 2 * step))
    return extract(field, lo, hi, step)


def skin_inner_surface(envelope: Envelope, thickness: float, step: float, device="cpu"):
    """(vertices, faces) of the envelope inset by ``thickness`` (the inner surface of a skin)."""
    lo, hi = envelope.bounds
    return extract(InsetField(envelope, thickness, device), lo - 2 * step, hi + 2 * step, step)
