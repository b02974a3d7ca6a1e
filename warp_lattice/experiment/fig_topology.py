"""Figures 21-25: valence distributions, average valence, and the valence-distribution PCA."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_lattice.experiment.dataset import Dataset
from warp_lattice.experiment.plotting import STATES, empty, figure, finish, plot_means, plot_references, plot_runs, save


def fig21(ds: Dataset, path: Path) -> Path:
    fig, axes = figure(9.6, 4.6, ncols=2)
    for ax, state in zip(axes, STATES, strict=True):
        counts, h = ds.mean_histograms(state)
        if not counts or not h.size:
            empty(ax, "no runs")
            continue
        total = h.sum(axis=1, keepdims=True)
        frac = np.divide(h, total, out=np.zeros_like(h), where=total > 0)
        width = max(13, frac.shape[1])
        img = np.zeros((len(counts), width))
        img[:, : frac.shape[1]] = frac
        im = ax.imshow(img, aspect="auto", origin="lower", cmap="magma_r", interpolation="nearest",
                       extent=(-0.5, width - 0.5, -0.5, len(counts) - 0.5), vmin=0)
        step = max(1, len(counts) // 12)
        ax.set_yticks(range(0, len(counts), step), [str(c) for c in counts[::step]], fontsize=7)
        ax.set_xticks(range(width))
        ax.tick_params(labelsize=7)
        ax.set_xlabel("valence")
        ax.set_ylabel("nodes N")
        ax.set_title(state.replace("_", " "), fontsize=9)
        fig.colorbar(im, ax=ax, label="fraction of nodes (mean of seeds)")
    fig.suptitle("Fig. 21: valence distribution of every population member", fontsize=10)
    return save(fig, path)


def _valence_runs(ds: Dataset, path: Path, state: str, number: int) -> Path:
    fig, ax = figure()
    plot_runs(ax, ds, state, "average_valence")
    plot_means(ax, ds, "average_valence", states=(state,))
    plot_references(ax, ds, "average_valence")
    finish(ax, ds, "average valence 2E/N", f"Fig. {number}: average valence of every run, {state.replace('_', ' ')}")
    return save(fig, path)


def fig22(ds: Dataset, path: Path) -> Path:
    return _valence_runs(ds, path, "before_compression", 22)


def fig23(ds: Dataset, path: Path) -> Path:
    return _valence_runs(ds, path, "after_compression", 23)


def fig24(ds: Dataset, path: Path) -> Path:
    fig, ax = figure()
    plot_means(ax, ds, "average_valence")
    plot_references(ax, ds, "average_valence")
    n, v = ds.mean_series("after_compression", "average_valence")
    ok = np.isfinite(v) & (n > 0)
    if ok.sum() >= 3:
        b, a = np.polyfit(np.log(n[ok]), v[ok], 1)
        x = np.linspace(n[ok].min(), n[ok].max(), 100)
        ax.plot(x, a + b * np.log(x), color="black", lw=1, ls="-.", label=f"fit {a:.2f} + {b:.2f} ln N (after)")
    ax.axhline(8, color="#999999", lw=0.8, ls=":")
    finish(ax, ds, "average valence 2E/N", "Fig. 24: average valence of the population members")
    return save(fig, path)


def fig25(ds: Dataset, path: Path) -> Path:
    fig, axes = figure(10.0, 4.8, ncols=2)
    for ax, state in zip(axes, STATES, strict=True):
        p = ds.pca.get(state)
        if p is None or len(p["components"]) < 2:
            empty(ax, "PCA needs at least 2 node counts")
            continue
        s = np.asarray(p["scores"])
        counts = p["counts"]
        sc = ax.scatter(s[:, 0], s[:, 1], c=counts, cmap="viridis", s=16, zorder=3)
        for k, (x, y) in enumerate(s[:, :2]):
            ax.annotate(str(k + 1), (x, y), fontsize=5, xytext=(2, 2), textcoords="offset points")
        comps = np.asarray(p["components"])[:2]
        reach = float(np.abs(s[:, :2]).max()) or 1.0
        for v in range(comps.shape[1]):  # biplot: each valence's loading on PC1, PC2
            lx, ly = comps[0, v] * reach, comps[1, v] * reach
            if np.hypot(lx, ly) > 0.15 * reach:
                ax.annotate("", (lx, ly), (0, 0), arrowprops={"arrowstyle": "->", "color": "#aa3333", "lw": 0.7})
                ax.text(lx * 1.08, ly * 1.08, f"v{v}", color="#aa3333", fontsize=7, ha="center", va="center")
        ax.set_xlim(-1.3 * reach, 1.3 * reach)
        ax.set_ylim(-1.3 * reach, 1.3 * reach)
        r = np.asarray(p["explained_variance_ratio"])
        ax.set_xlabel(f"PC1 ({100 * r[0]:.0f} % of variance)")
        ax.set_ylabel(f"PC2 ({100 * r[1]:.0f} % of variance)")
        ax.set_title(state.replace("_", " "), fontsize=9)
        ax.grid(alpha=0.3, lw=0.5)
        ax.tick_params(labelsize=7)
        fig.colorbar(sc, ax=ax, label="nodes N")
    fig.suptitle("Fig. 25: PCA of the valence distributions (labels: index by node count; arrows: valence "
                 "loadings)", fontsize=9)
    return save(fig, path)


FIGURES = {"fig21_valence_distribution.png": fig21, "fig22_valence_runs_before.png": fig22,
           "fig23_valence_runs_after.png": fig23, "fig24_valence_mean.png": fig24, "fig25_pca.png": fig25}
