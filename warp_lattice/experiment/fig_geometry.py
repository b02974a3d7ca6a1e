"""Figures 16-20: connections, mean length and length deviation over the node count."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_lattice.experiment.dataset import Dataset
from warp_lattice.experiment.plotting import (
    REF_STYLE,
    STATES,
    figure,
    finish,
    plot_means,
    plot_references,
    plot_runs,
    save,
    x_limit,
)


def fig16(ds: Dataset, path: Path) -> Path:
    fig, ax = figure()
    plot_means(ax, ds, "springs")
    plot_references(ax, ds, "springs")
    n = np.linspace(4, x_limit(ds), 50)
    ax.plot(n, 3 * n - 6, color="black", lw=1, ls="-.", label="Laman 3N-6")
    finish(ax, ds, "connections E", "Fig. 16: number of connections")
    return save(fig, path)


def fig17(ds: Dataset, path: Path) -> Path:
    fig, ax = figure()
    plot_means(ax, ds, "mean_length")
    plot_references(ax, ds, "mean_length")
    t = ds.threshold
    if t:
        label = (f"sphere packing threshold: {t['scp_nodes']} SCP vs {t['fcc_nodes']} FCC spheres "
                 f"(side {t['per_side']} d)")
        if t["scp_nodes"] <= x_limit(ds) * 1.5:
            ax.axvline(t["scp_nodes"], color="#555555", lw=1, ls="--", label=label)
        else:
            ax.plot([], [], ls="none", label=f"{label}: beyond this range")
    finish(ax, ds, "mean strut length (scene units)", "Fig. 17: mean length and the sphere packing threshold")
    if t and t["scp_nodes"] <= x_limit(ds) * 1.5:
        ax.set_xlim(0, max(x_limit(ds), t["scp_nodes"] * 1.06))
    return save(fig, path)


def _deviation_runs(ds: Dataset, path: Path, state: str, number: int) -> Path:
    fig, ax = figure()
    plot_runs(ax, ds, state, "mean_abs_deviation_pct")
    plot_means(ax, ds, "mean_abs_deviation_pct", states=(state,))
    finish(ax, ds, "mean abs. deviation (% of mean length)",
           f"Fig. {number}: % length deviation of every run, {state.replace('_', ' ')}")
    return save(fig, path)


def fig18(ds: Dataset, path: Path) -> Path:
    return _deviation_runs(ds, path, "before_compression", 18)


def fig19(ds: Dataset, path: Path) -> Path:
    return _deviation_runs(ds, path, "after_compression", 19)


def fig20(ds: Dataset, path: Path) -> Path:
    fig, ax = figure()
    plot_means(ax, ds, "mean_abs_deviation_pct", STATES, errorbars=True)
    top = x_limit(ds)
    for kind in ("fcc", "hcp", "scp"):  # where the engineered samples are (their deviation is 0)
        n, _ = ds.ref_series(kind, "nodes")
        n = n[n <= top]
        st = REF_STYLE[kind]
        ax.plot(n, np.zeros_like(n), ls="none", marker=st["marker"], color=st["color"], ms=5,
                label=f"{st['label']} sample counts (deviation 0)")
    finish(ax, ds, "mean abs. deviation (% of mean length)",
           "Fig. 20: mean % length deviation of the seeds (bars: std across seeds)")
    return save(fig, path)


FIGURES = {"fig16_connections.png": fig16, "fig17_mean_length.png": fig17,
           "fig18_deviation_runs_before.png": fig18, "fig19_deviation_runs_after.png": fig19,
           "fig20_deviation_mean.png": fig20}
