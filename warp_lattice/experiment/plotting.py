"""Shared matplotlib helpers of the experiment's figures: Agg canvas, styles, common layers.

Figures are small PNGs (6.4 x 4 in at 100 dpi unless a figure needs more); no pyplot, no
global backend change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from warp_lattice.experiment.dataset import Dataset

DPI = 100
STATE_STYLE = {
    "before_compression": {"color": "#1f77b4", "marker": "o", "label": "generated, before compression"},
    "after_compression": {"color": "#d62728", "marker": "s", "label": "generated, after compression"},
}
REF_STYLE = {
    "fcc": {"color": "#2ca02c", "marker": "^", "ls": "--", "label": "FCC"},
    "hcp": {"color": "#9467bd", "marker": "v", "ls": "--", "label": "HCP"},
    "scp": {"color": "#ff7f0e", "marker": "D", "ls": ":", "label": "SCP"},
}
STATES = tuple(STATE_STYLE)


def figure(width: float = 6.4, height: float = 4.0, ncols: int = 1, nrows: int = 1):
    """(fig, axes): a constrained-layout figure on an Agg canvas; ``axes`` is one Axes or a flat list."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, ncols, k + 1) for k in range(nrows * ncols)]
    return fig, (axes[0] if len(axes) == 1 else axes)


def save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def x_limit(ds: Dataset) -> float:
    return max(ds.counts) * 1.06 + 1 if ds.counts else 1.0


def plot_means(ax, ds: Dataset, column: str, states=STATES, line: bool = True, errorbars: bool = False) -> None:
    """The per-count means of ``column`` for each state (error bars: the seeds' sample std)."""
    for state in states:
        n, v = ds.mean_series(state, column)
        st = STATE_STYLE[state]
        if errorbars:
            _, s = ds.mean_series(state, f"{column}_std")
            ax.errorbar(n, v, yerr=np.nan_to_num(s), color=st["color"], marker=st["marker"], ms=3, lw=1,
                        ls="-" if line else "none", capsize=1.5, label=f"{st['label']} (mean of seeds)")
        else:
            ax.plot(n, v, color=st["color"], marker=st["marker"], ms=3, lw=1 if line else 0,
                    label=f"{st['label']} (mean of seeds)")


def plot_runs(ax, ds: Dataset, state: str, column: str) -> None:
    """Every run of ``state`` as a small point."""
    n, _, v = ds.run_series(state, column)
    st = STATE_STYLE[state]
    ax.scatter(n, v, s=7, color=st["color"], alpha=0.55, linewidths=0, label=f"{st['label']}, every run")


def plot_references(ax, ds: Dataset, column: str, kinds=("fcc", "hcp", "scp")) -> None:
    """The engineered references of ``column`` up to the plot's node range."""
    top = x_limit(ds)
    for kind in kinds:
        n, v = ds.ref_series(kind, column)
        keep = (n <= top) & np.isfinite(v)
        if keep.any():
            st = REF_STYLE[kind]
            ax.plot(n[keep], v[keep], color=st["color"], marker=st["marker"], ls=st["ls"], ms=4, lw=1,
                    label=st["label"])


def finish(ax, ds: Dataset, ylabel: str, title: str, legend: bool = True, xlabel: str = "nodes N") -> None:
    ax.set_xlim(0, x_limit(ds))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, lw=0.5)
    ax.tick_params(labelsize=8)
    if legend:
        ax.legend(fontsize=7, frameon=False)


def empty(ax, text: str) -> None:
    """An axes that says why it has no data."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9, color="#666666")
    ax.set_xticks([])
    ax.set_yticks([])
