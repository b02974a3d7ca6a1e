"""Figures 13-15: the length deviation over the runtime of the algorithm, from the runs' logs."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from warp_lattice.experiment.counts import FIGURE13_COUNTS
from warp_lattice.experiment.dataset import Dataset
from warp_lattice.experiment.plotting import empty, figure, save


def pick_counts(available: list[int], wanted=FIGURE13_COUNTS, k: int = 4) -> list[int]:
    """The wanted counts that are present, else ``k`` counts spread over the available ones."""
    chosen = [n for n in wanted if n in available]
    if chosen:
        return chosen[:k]
    if len(available) <= k:
        return list(available)
    idx = np.linspace(0, len(available) - 1, k).round().astype(int)
    return [available[i] for i in sorted(set(idx))]


def _log(ds: Dataset, nodes: int, seed: int, column: str) -> tuple[np.ndarray, np.ndarray]:
    rows = ds.logs.get((nodes, seed), [])
    it = np.array([r["iteration"] for r in rows], float)
    v = np.array([np.nan if r.get(column) is None else r[column] for r in rows], float)
    return it, v


def seed_mean_log(ds: Dataset, nodes: int, column: str) -> tuple[np.ndarray, np.ndarray]:
    """The mean over the seeds of ``column`` at each logged iteration, over the runs still going then."""
    series = [_log(ds, nodes, s, column) for s in ds.seeds if (nodes, s) in ds.logs]
    if not series:
        return np.zeros(0), np.zeros(0)
    grid = np.unique(np.concatenate([it for it, _ in series]))
    stack = np.full((len(series), len(grid)), np.nan)
    for k, (it, v) in enumerate(series):
        stack[k, np.searchsorted(grid, it)] = v
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # iterations that no run reached
        return grid, np.nanmean(stack, axis=0)


def fig13(ds: Dataset, path: Path) -> Path:
    counts = pick_counts(ds.counts)
    fig, ax = figure()
    seed = ds.seeds[0] if ds.seeds else None
    for n in counts:
        it, v = _log(ds, n, seed, "mean_abs_deviation")
        ax.plot(it, v, lw=1, label=f"{n} nodes (seed {seed})")
    if not counts:
        empty(ax, "no runs")
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean |length - mean length| (scene units)")
    ax.set_title("Fig. 13: absolute average length deviation during runtime, single runs", fontsize=10)
    ax.grid(alpha=0.3, lw=0.5)
    ax.legend(fontsize=7, frameon=False)
    return save(fig, path)


def fig14(ds: Dataset, path: Path) -> Path:
    counts = pick_counts(ds.counts, k=2)[:2]
    fig, axes = figure(9.6, 3.8, ncols=max(len(counts), 1))
    axes = axes if isinstance(axes, list) else [axes]
    for ax, n in zip(axes, counts, strict=False):
        for s in ds.seeds:
            if (n, s) in ds.logs:
                it, v = _log(ds, n, s, "mean_abs_deviation")
                ax.plot(it, v, lw=0.7, alpha=0.7, label=f"seed {s}")
        grid, m = seed_mean_log(ds, n, "mean_abs_deviation")
        ax.plot(grid, m, color="black", lw=1.6, label="mean of the runs")
        ax.set_title(f"{n} nodes", fontsize=9)
        ax.set_xlabel("iteration")
        ax.set_ylabel("mean abs. deviation (scene units)")
        ax.grid(alpha=0.3, lw=0.5)
        ax.legend(fontsize=6, frameon=False)
    if not counts:
        empty(axes[0], "no runs")
    fig.suptitle("Fig. 14: absolute average length deviation during runtime, every run and their mean", fontsize=10)
    return save(fig, path)


def fig15(ds: Dataset, path: Path) -> Path:
    fig, ax = figure()
    counts = ds.counts
    norm = Normalize(min(counts, default=0), max(counts, default=1))
    sm = ScalarMappable(norm=norm, cmap="viridis")
    for n in counts:
        grid, m = seed_mean_log(ds, n, "mean_abs_deviation_pct")
        ax.plot(grid, m, lw=0.7, color=sm.to_rgba(n))
    if not counts:
        empty(ax, "no runs")
    else:
        fig.colorbar(sm, ax=ax, label="nodes N")
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean abs. deviation (% of the mean length)")
    ax.set_title("Fig. 15: % length deviation during runtime, mean of the seeds, every N", fontsize=10)
    ax.grid(alpha=0.3, lw=0.5)
    return save(fig, path)


FIGURES = {"fig13_deviation_runtime.png": fig13, "fig14_deviation_runs.png": fig14,
           "fig15_deviation_pct_runtime.png": fig15}
