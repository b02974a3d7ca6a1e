"""From relative parameters to scene units: the scale rule.

Thesis constants hold for a cube of side 1000. Every length is taken relative to L (the
edge of the cube of the envelope's volume), so that cube gives exactly the thesis's
numbers. For large N the expected spacing s = L / N^(1/3) is tiny against L; above
``step_reference_nodes`` (N_ref) the steps shrink in proportion to the spacing:

    factor = min(1, (N_ref / N)^(1/3))
    l0_step = controller.l0_step * L * factor          (thesis 0.1)
    v_eps   = controller.v_eps   * L * factor          (thesis 0.01)
    pad_step = compression.pad_step_ratio * l0_step

so the number of iterations that l0 needs to grow from 0 to the spacing stays about
N_ref^(-1/3) / l0_step (1,000 iterations) at any N, and equilibrium is judged against
the same fraction of the spacing.
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import Params


@dataclass(frozen=True)
class Scale:
    """Scene-unit constants of one run."""

    L: float
    """Edge of the cube of the envelope's volume."""
    spacing: float
    """Expected node spacing L / N^(1/3)."""
    factor: float
    """min(1, (N_ref / N)^(1/3))."""
    l0_step: float
    v_eps: float
    pad_step: float
    l0_start: float
    nodes: int = 1
    """N."""


def run_scale(params: Params, volume: float) -> Scale:
    """The :class:`Scale` of a run with these parameters in an envelope of this volume."""
    L = volume ** (1.0 / 3.0)
    n = params.simulation.nodes
    c = params.controller
    factor = min(1.0, (c.step_reference_nodes / n) ** (1.0 / 3.0))
    l0_step = c.l0_step * L * factor
    return Scale(
        L=L,
        nodes=n,
        spacing=L / n ** (1.0 / 3.0),
        factor=factor,
        l0_step=l0_step,
        v_eps=c.v_eps * L * factor,
        pad_step=params.compression.pad_step_ratio * l0_step,
        l0_start=c.l0_start * L,
    )
