"""Figures 26-31 (the structural test of Appendix I.10) and figure 32 (the correlation matrix)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection

from warp_lattice.experiment.dataset import CORRELATION_COLUMNS, GOOD_CORRELATION, Dataset, good_counts
from warp_lattice.experiment.fig_runtime import pick_counts
from warp_lattice.experiment.plotting import STATES, empty, figure, finish, plot_means, plot_references, plot_runs, save
from warp_lattice.experiment.record import lattice_from_record

COMPRESSION, TENSION, NEUTRAL = "#1f4fd6", "#d62728", "#9a9a9a"
STRAIN_TOLERANCE = 1e-9
"""|strain| (fraction) below which a strut counts as unstrained (the gravity test's default)."""


def fig26(ds: Dataset, path: Path, device: str = "cpu") -> Path:
    """Indicative members after the gravity test, front view: compression blue (thick), tension red."""
    from warp_lattice.analysis.structure import dynamic_gravity_test

    counts = pick_counts(ds.counts)
    fig, axes = figure(10.0, 3.2, ncols=max(len(counts), 1))
    axes = axes if isinstance(axes, list) else [axes]
    by_key = {(r["task"]["nodes"], r["task"]["seed"]): r for r in ds.records}
    for ax, n in zip(axes, counts, strict=False):
        rec = next((by_key[(n, s)] for s in ds.seeds if (n, s) in by_key
                    and "after_compression" in (by_key[(n, s)].get("states") or {})), None)
        if rec is None:
            empty(ax, f"{n} nodes: no after-compression state")
            continue
        lat = lattice_from_record(rec["states"]["after_compression"])
        res = dynamic_gravity_test(lat, device=device, return_positions=True)
        p, strain = np.asarray(res["positions"]), np.asarray(res["strains"])
        seg = p[lat.edges][:, :, [0, 2]]
        comp, tens = strain < -STRAIN_TOLERANCE, strain > STRAIN_TOLERANCE
        ax.add_collection(LineCollection(seg[~comp & ~tens], colors=NEUTRAL, linewidths=0.6))
        ax.add_collection(LineCollection(seg[tens], colors=TENSION, linewidths=0.6))
        ax.add_collection(LineCollection(seg[comp], colors=COMPRESSION, linewidths=1.8))
        ax.scatter(p[:, 0], p[:, 2], s=3, c="black", zorder=3)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(f"{n} nodes, seed {rec['task']['seed']}\n{int(comp.sum())} compressed, "
                     f"{int(tens.sum())} tensioned", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    if not counts:
        empty(axes[0], "no runs")
    fig.suptitle("Fig. 26: members after the gravity test, front view "
                 "(blue, thick: compression; red: tension; grey: unstrained)", fontsize=9)
    return save(fig, path)


def _structural(ds: Dataset, path: Path, column: str, ylabel: str, title: str, kinds=("fcc", "hcp", "scp"),
                runs: bool = False, hline: tuple[float, str] | None = None) -> Path:
    fig, ax = figure()
    if runs:
        plot_runs(ax, ds, "after_compression", column)
    plot_means(ax, ds, column, STATES)
    plot_references(ax, ds, column, kinds)
    if hline is not None:
        ax.axhline(hline[0], color="#555555", lw=0.9, ls=":", label=hline[1])
    finish(ax, ds, ylabel, title)
    return save(fig, path)


def fig27(ds, path):
    return _structural(ds, path, "strain_pct", "mean |strain| (%)", "Fig. 27: average strain under gravity")


def fig28(ds, path):
    return _structural(ds, path, "strain_per_node_pct", "mean |strain| / N (%)",
                       "Fig. 28: average strain with the effect of gravity normalised (/ N)")


def fig29(ds, path):
    return _structural(ds, path, "displacement", "mean node displacement (scene units)",
                       "Fig. 29: average node displacement under gravity")


def fig30(ds, path):
    return _structural(ds, path, "centroid_displacement", "centroid displacement (scene units)",
                       "Fig. 30: centroid displacement under gravity")


def fig31(ds, path):
    return _structural(ds, path, "compression_tension_ratio", "compressed / tensioned struts",
                       "Fig. 31: compressed / tensioned ratio (SCP not drawn, as in the thesis)",
                       kinds=("fcc", "hcp"), runs=True, hline=(1.5, "1.5 (the thesis's limit for large N)"))


def fig32(ds: Dataset, path: Path) -> Path:
    from warp_lattice.experiment.statements import THESIS_CORRELATION, THESIS_PRINTED_GOOD

    fig, axes = figure(12.0, 5.4, ncols=2)
    labels = [label for label, _ in CORRELATION_COLUMNS]
    mats = [(ds.correlation["matrix"] if ds.correlation else None, "this reproduction (per-count means, after)"),
            (THESIS_CORRELATION, "the thesis (figure 32)")]
    for k, (ax, (m, title)) in enumerate(zip(axes, mats, strict=True)):
        if m is None:
            empty(ax, "needs at least 3 node counts")
            continue
        m = np.asarray(m, float)
        im = ax.imshow(m, cmap="RdBu_r", vmin=-1, vmax=1)
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                txt = "-" if np.isnan(m[i, j]) else f"{m[i, j]:.2f}"
                strong = np.isfinite(m[i, j]) and abs(m[i, j]) > GOOD_CORRELATION
                ax.text(j, i, txt, ha="center", va="center", fontsize=6, fontweight="bold" if strong else "normal")
        g = good_counts(m)
        ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right", fontsize=7)
        ticks = [f"{lab} ({c}/8)" for lab, c in zip(labels, g, strict=True)]
        if k == 1:  # the thesis's own (k/8) labels do not all follow from its values
            ticks = [f"{t[:-1]}; printed {p}/8)" if p != c else t
                     for t, c, p in zip(ticks, g, THESIS_PRINTED_GOOD, strict=True)]
        ax.set_yticks(range(len(labels)), ticks, fontsize=7)
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle("Fig. 32: pairwise correlations (bold: |r| > 0.7; (k/8): good correlations of that row)",
                 fontsize=10)
    return save(fig, path)


FIGURES = {"fig26_gravity_members.png": fig26, "fig27_strain.png": fig27, "fig28_strain_per_node.png": fig28,
           "fig29_displacement.png": fig29, "fig30_centroid_displacement.png": fig30,
           "fig31_compression_tension_ratio.png": fig31, "fig32_correlation.png": fig32}
