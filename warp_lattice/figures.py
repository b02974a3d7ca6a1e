"""PNG figures of one lattice: views, axial forces, valence and strut-length histograms.

Matplotlib through its Agg canvas only (no pyplot, no screen, no global backend change).
Struts are drawn as one ``LineCollection`` / ``Line3DCollection`` per view, so 10^4 struts
stay fast. The views are the thesis's three orthographic projections (top, front, side)
plus a perspective view; struts are coloured by their length deviation from the mean with
:func:`warp_lattice.record.usd.deviation_colors` (green near the mean, blue shorter, red
longer, full colour at +-10 %), as in the USD output. Axial forces are drawn in the manner
of the thesis's figure 26: compression blue, tension red, line width by |force|.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from warp_lattice.lattice import Lattice
from warp_lattice.record.usd import deviation_colors

DEVIATION_SPAN = 0.1
"""Relative length deviation drawn in full blue / red (the default of ``deviation_colors``)."""

COMPRESSION_COLOR = "#1f4fd6"
TENSION_COLOR = "#d62728"
NEUTRAL_COLOR = "#8c8c8c"
NODE_COLOR = "#222222"
ENVELOPE_FILL = "#e9eef6"
ENVELOPE_EDGE = "#9aa7bd"

# (title, horizontal axis, vertical axis) of the orthographic projections
_PROJECTIONS = (("top (X-Y)", 0, 1), ("front (X-Z)", 0, 2), ("side (Y-Z)", 1, 2))
_AXIS_NAMES = "XYZ"
_DPI = 110


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _deviation_cmap() -> ListedColormap:
    r = np.linspace(-1.0, 1.0, 256)
    return ListedColormap(deviation_colors(1.0 + DEVIATION_SPAN * r, span=DEVIATION_SPAN), name="deviation")


def _bounds(lattice: Lattice, envelope) -> np.ndarray:
    pts = [lattice.positions] if lattice.n_nodes else []
    if envelope is not None:
        pts.append(np.asarray(envelope.bounds))
    if not pts:
        return np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    size = max(float((hi - lo).max()), 1e-12)
    grow = np.maximum(0.15 * size - (hi - lo), 0.0) / 2  # a flat lattice still gets a readable slab
    pad = 0.04 * size
    return np.stack([lo - grow - pad, hi + grow + pad])


def _draw_projection(ax, lattice: Lattice, a: int, b: int, colors, widths, envelope, bounds, node_size: float):
    if envelope is not None:
        tri = np.asarray(envelope.vertices)[np.asarray(envelope.faces)][:, :, [a, b]]
        ax.add_collection(PolyCollection(tri, facecolors=ENVELOPE_FILL, edgecolors="none", zorder=0))
        lo, hi = np.asarray(envelope.bounds)
        ax.add_patch(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b], fill=False, ls="--", lw=0.8,
                               ec=ENVELOPE_EDGE, zorder=1))
    if lattice.n_edges:
        seg = lattice.positions[lattice.edges][:, :, [a, b]]
        ax.add_collection(LineCollection(seg, colors=colors, linewidths=widths, zorder=2, capstyle="round"))
    if lattice.n_nodes:
        ax.scatter(lattice.positions[:, a], lattice.positions[:, b], s=node_size, c=NODE_COLOR, zorder=3,
                   linewidths=0)
    ax.set_xlim(bounds[0, a], bounds[1, a])
    ax.set_ylim(bounds[0, b], bounds[1, b])
    ax.set_aspect("equal")
    ax.set_xlabel(_AXIS_NAMES[a])
    ax.set_ylabel(_AXIS_NAMES[b])
    ax.tick_params(labelsize=8)


def _draw_perspective(ax, lattice: Lattice, colors, widths, envelope, bounds, node_size: float):
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    if envelope is not None:
        lo, hi = np.asarray(envelope.bounds)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        box = [(corners[i], corners[j]) for i in range(8) for j in range(i + 1, 8)
               if np.count_nonzero(np.abs(corners[i] - corners[j]) > 0) == 1]
        ax.add_collection3d(Line3DCollection(box, colors=ENVELOPE_EDGE, linewidths=0.8, linestyles="--"))
    if lattice.n_edges:
        ax.add_collection3d(Line3DCollection(lattice.positions[lattice.edges], colors=colors, linewidths=widths))
    if lattice.n_nodes:
        p = lattice.positions
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=node_size, c=NODE_COLOR, depthshade=False, linewidths=0)
    ax.set_proj_type("persp", focal_length=0.4)
    ax.view_init(elev=22, azim=-58)
    ax.set_xlim(bounds[0, 0], bounds[1, 0])
    ax.set_ylim(bounds[0, 1], bounds[1, 1])
    ax.set_zlim(bounds[0, 2], bounds[1, 2])
    ax.set_box_aspect(tuple(np.maximum(bounds[1] - bounds[0], 1e-12)), zoom=1.1)
    ax.set_xlabel("X", fontsize=8)
    ax.set_ylabel("Y", fontsize=8)
    ax.set_zlabel("Z", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.locator_params(nbins=5)
    ax.set_title("perspective")


def _views_figure(lattice: Lattice, envelope, colors, widths, title: str):
    fig = _figure(11.0, 10.0)
    bounds = _bounds(lattice, envelope)
    node_size = float(np.clip(900.0 / max(lattice.n_nodes, 1) ** 0.8, 1.0, 24.0))
    axes = []
    for k, (name, a, b) in enumerate(_PROJECTIONS):
        ax = fig.add_subplot(2, 2, k + 1)
        _draw_projection(ax, lattice, a, b, colors, widths, envelope, bounds, node_size)
        ax.set_title(name)
        axes.append(ax)
    ax3 = fig.add_subplot(2, 2, 4, projection="3d")
    _draw_perspective(ax3, lattice, colors, widths, envelope, bounds, node_size)
    axes.append(ax3)
    if title:
        fig.suptitle(title)
    return fig, axes


def _summary(lattice: Lattice) -> str:
    lengths = lattice.lengths()
    if not len(lengths):
        return f"{lattice.n_nodes} nodes, no struts"
    mean = float(lengths.mean())
    dev = 100.0 * float(np.abs(lengths - mean).mean()) / mean if mean > 0 else 0.0
    return (f"{lattice.n_nodes} nodes, {lattice.n_edges} struts, mean length {mean:.4g} "
            f"(mean abs. deviation {dev:.2f} %)")


def lattice_views(lattice: Lattice, path: Path, *, title: str = "", envelope=None) -> Path:
    """Top, front, side and perspective views, struts coloured by length deviation from the mean."""
    lengths = lattice.lengths()
    colors = deviation_colors(lengths, span=DEVIATION_SPAN)
    width = 1.6 if lattice.n_edges < 500 else 0.9 if lattice.n_edges < 5000 else 0.5
    heading = f"{title}\n{_summary(lattice)}" if title else _summary(lattice)
    fig, axes = _views_figure(lattice, envelope, colors, width, heading)
    sm = _scalar_mappable()
    cb = fig.colorbar(sm, ax=axes, shrink=0.6, pad=0.02, extend="both")
    cb.set_label("strut length deviation from the mean (%)")
    fig.savefig(path, dpi=_DPI)
    return path


def gallery_grid(items, path: Path, *, columns: int = 4, title: str = "") -> Path:
    """One perspective view per (caption, lattice) of ``items`` in a grid: the lattice's envelope as a faint
    surface, struts coloured by length deviation from the mean (e.g. the shape gallery after compression)."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    items = list(items)
    rows = max(1, -(-len(items) // columns))
    fig = _figure(3.4 * columns, 3.3 * rows + (0.4 if title else 0.0))
    for k, (caption, lattice) in enumerate(items):
        ax = fig.add_subplot(rows, columns, k + 1, projection="3d")
        env = lattice.envelope
        bounds = _bounds(lattice, env)
        if env is not None:
            ax.add_collection3d(Poly3DCollection(np.asarray(env.vertices)[np.asarray(env.faces)], facecolors="#9aa7b8",
                                                 edgecolors="none", alpha=0.07))
        if lattice.n_edges:
            ax.add_collection3d(Line3DCollection(lattice.positions[lattice.edges], linewidths=1.0,
                                                 colors=deviation_colors(lattice.lengths(), span=DEVIATION_SPAN)))
        p = lattice.positions
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=4, c=NODE_COLOR, depthshade=False, linewidths=0)
        ax.set_proj_type("persp", focal_length=0.4)
        ax.view_init(elev=22, azim=-58)
        for axis, lo, hi in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), bounds[0], bounds[1], strict=True):
            axis(lo, hi)
        ax.set_box_aspect(tuple(np.maximum(bounds[1] - bounds[0], 1e-12)), zoom=0.95)
        ax.set_axis_off()
        ax.set_title(caption, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=_DPI)
    return path


def _scalar_mappable():
    from matplotlib.cm import ScalarMappable

    sm = ScalarMappable(norm=Normalize(-100.0 * DEVIATION_SPAN, 100.0 * DEVIATION_SPAN), cmap=_deviation_cmap())
    sm.set_array([])
    return sm


def force_views(lattice: Lattice, axial_forces: np.ndarray, path: Path, *, title: str = "", envelope=None,
                load_case: str = "self-weight", unit: str = "N") -> Path:
    """The same views with compression blue and tension red, line width by |force| (thesis figure 26).

    ``load_case`` names what the forces answer (the heading says it) and ``unit`` is theirs (the legend's maxima).
    """
    f = np.asarray(axial_forces, dtype=np.float64).reshape(-1)
    if len(f) != lattice.n_edges:
        raise ValueError(f"axial_forces has {len(f)} values for {lattice.n_edges} struts")
    fmax = float(np.abs(f).max()) if len(f) else 0.0
    tol = 1e-9 * fmax
    comp, tens = f < -tol, f > tol
    colors = np.where(comp[:, None], _rgb(COMPRESSION_COLOR), np.where(tens[:, None], _rgb(TENSION_COLOR),
                                                                          _rgb(NEUTRAL_COLOR)))
    thick = 3.2 if lattice.n_edges < 500 else 2.0 if lattice.n_edges < 5000 else 1.2
    widths = np.where(comp | tens, 0.6 + thick * (np.abs(f) / fmax if fmax > 0 else 0.0), 0.8)
    order = np.argsort(np.abs(f), kind="stable")  # the most loaded struts drawn last, on top
    shown = Lattice(lattice.positions, lattice.edges[order])
    what = f"axial forces under {load_case}, in {unit}"
    heading = f"{title}\n{what}" if title else what
    fig, axes = _views_figure(shown, envelope, colors[order], widths[order], heading)
    most_comp, most_tens = (float(max(-f.min(), 0.0)), float(max(f.max(), 0.0))) if len(f) else (0.0, 0.0)
    handles = [
        Line2D([], [], color=COMPRESSION_COLOR, lw=3,
               label=f"compression ({int(comp.sum())} struts, max {most_comp:.3g} {unit})"),
        Line2D([], [], color=TENSION_COLOR, lw=3,
               label=f"tension ({int(tens.sum())} struts, max {most_tens:.3g} {unit})"),
        Line2D([], [], color=NEUTRAL_COLOR, lw=1, label=f"no force ({int(len(f) - comp.sum() - tens.sum())} struts)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False,
               title="line width proportional to |axial force|")
    fig.savefig(path, dpi=_DPI)
    return path


def _rgb(color: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(color))


def valence_histogram(lattice: Lattice, path: Path, *, title: str = "") -> Path:
    """Nodes per valence, the average valence 2E/N marked."""
    val = lattice.valence()
    counts = np.bincount(val) if len(val) else np.zeros(1, np.int64)
    fig = _figure(7.5, 4.6)
    ax = fig.add_subplot()
    xs = np.arange(len(counts))
    bars = ax.bar(xs, counts, color="#4a7fb5", edgecolor="#2b4f75", width=0.8)
    ax.bar_label(bars, labels=[str(c) if c else "" for c in counts], fontsize=8, padding=2)
    if len(val):
        mean = 2.0 * lattice.n_edges / lattice.n_nodes
        ax.axvline(mean, color="#c0392b", ls="--", lw=1.5, label=f"average valence 2E/N = {mean:.3f}")
        ax.legend(loc="upper left", frameon=False)
    ax.set_xticks(xs)
    ax.set_xlim(-0.6, max(len(counts) - 0.4, 12.6))
    ax.set_ylim(0, max(int(counts.max()), 1) * 1.18)
    ax.set_xlabel("valence (struts per node)")
    ax.set_ylabel("nodes")
    ax.set_title(f"{title}\nvalence histogram, {lattice.n_nodes} nodes" if title else
                 f"valence histogram, {lattice.n_nodes} nodes")
    fig.savefig(path, dpi=_DPI)
    return path


def length_histogram(lattice: Lattice, path: Path, *, title: str = "") -> Path:
    """Strut lengths, bars coloured like the struts, the mean and its mean absolute deviation marked."""
    lengths = lattice.lengths()
    fig = _figure(7.5, 4.6)
    ax = fig.add_subplot()
    if len(lengths):
        mean = float(lengths.mean())
        dev = float(np.abs(lengths - mean).mean())
        lo, hi = float(lengths.min()), float(lengths.max())
        bins = int(np.clip(np.sqrt(len(lengths)) * 2, 10, 60))
        uniform = hi - lo <= 1e-9 * max(abs(mean), 1e-300)
        if uniform:  # one length (an engineered lattice): one bar centred on it
            lo, hi, bins = mean * 0.995, mean * 1.005, 1
        counts, edges = np.histogram(lengths, bins=bins, range=(lo, hi))
        centres = 0.5 * (edges[:-1] + edges[1:])
        # the struts' colours at the bin centres, measured from the lattice's mean (not the bins')
        r = np.clip((centres - mean) / (DEVIATION_SPAN * mean), -1, 1) if mean > 0 else np.zeros_like(centres)
        colors = _deviation_cmap()(0.5 + 0.5 * r)
        ax.bar(centres, counts, width=np.diff(edges) * 0.95, color=colors, edgecolor="#555555", linewidth=0.4)
        ax.axvspan(mean - dev, mean + dev, color="#888888", alpha=0.15,
                   label=f"mean abs. deviation {dev:.4g} ({100 * dev / mean if mean > 0 else 0:.2f} %)")
        ax.axvline(mean, color="#222222", ls="--", lw=1.5, label=f"mean {mean:.4g}")
        ax.legend(loc="upper right", frameon=False, fontsize=9)
        ax.set_ylim(0, max(int(counts.max()), 1) * 1.15)
        if uniform:
            ax.set_xlim(mean * 0.95, mean * 1.05)
    ax.set_xlabel("strut length (scene units)")
    ax.set_ylabel("struts")
    ax.set_title(f"{title}\nstrut lengths, {lattice.n_edges} struts" if title else
                 f"strut lengths, {lattice.n_edges} struts")
    fig.savefig(path, dpi=_DPI)
    return path


def write_figures(lattice: Lattice, folder, *, prefix: str = "", title: str = "", axial_forces=None,
                  envelope=None, load_case: str = "self-weight", force_unit: str = "N") -> list[Path]:
    """Write the lattice's PNG figures into ``folder`` (created) and return their paths.

    ``{prefix}views.png`` (top, front, side, perspective; struts by length deviation),
    ``{prefix}forces.png`` (only with ``axial_forces``, (E,) + tension: compression blue,
    tension red, width by |force|), ``{prefix}valence.png`` and ``{prefix}lengths.png``.
    ``envelope`` (default: the lattice's own, if any) is drawn lightly: its silhouette and
    bounding box in the projections, its bounding box in the perspective view.
    """
    if axial_forces is not None and np.size(axial_forces) != lattice.n_edges:
        raise ValueError(f"axial_forces has {np.size(axial_forces)} values for {lattice.n_edges} struts")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if envelope is None:
        envelope = lattice.envelope
    paths = [lattice_views(lattice, folder / f"{prefix}views.png", title=title, envelope=envelope)]
    if axial_forces is not None:
        paths.append(force_views(lattice, axial_forces, folder / f"{prefix}forces.png", title=title,
                                 envelope=envelope, load_case=load_case, unit=force_unit))
    paths.append(valence_histogram(lattice, folder / f"{prefix}valence.png", title=title))
    paths.append(length_histogram(lattice, folder / f"{prefix}lengths.png", title=title))
    return paths
