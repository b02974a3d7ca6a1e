"""All the experiment's figures (the thesis's 13-32) into ``results/figures/``."""

from __future__ import annotations

import sys
import traceback
from pathlib import Path

from warp_lattice.experiment import fig_geometry, fig_runtime, fig_structure, fig_topology
from warp_lattice.experiment.dataset import Dataset

FIGURES = {**fig_runtime.FIGURES, **fig_geometry.FIGURES, **fig_topology.FIGURES, **fig_structure.FIGURES}
"""File name -> drawing function ``(dataset, path) -> path``, in figure order."""


def write_figures(ds: Dataset, folder: str | Path, device: str = "cpu") -> tuple[list[Path], dict[str, str]]:
    """Draw every figure into ``folder``; returns (written paths, {file name: error} of those that failed).

    A figure that fails does not stop the others; its error (and traceback, on stderr) is
    returned so the report can say so.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written, errors = [], {}
    for name, draw in FIGURES.items():
        try:
            if draw is fig_structure.fig26:
                written.append(draw(ds, folder / name, device=device))
            else:
                written.append(draw(ds, folder / name))
        except Exception as exc:  # keep drawing the others; the report names the failure
            errors[name] = f"{type(exc).__name__}: {exc}"
            traceback.print_exc(file=sys.stderr)
    return written, errors
