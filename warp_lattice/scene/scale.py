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

``controller.pace = "spacing"`` ties every step to the spacing at every N instead:

    l0_step = spacing_l0_step * s,  v_eps = spacing_v_eps * s,  pad_step = spacing_pad_step * s

(the defaults 1e-3, 1e-4, 1e-2: the thesis's l0 step and equilibrium speed at N_ref and a pad 10
times faster), so a run's length no longer grows with N through its steps:
the pad's travel is (height / 2) / pad_step = N^(1/3) / 2 / spacing_pad_step iterations in the cube, or at most
``spacing_pad_stroke`` where that is set: pad_step = max(spacing_pad_step * s, L / (2 spacing_pad_stroke)).
"""

from __future__ import annotations

from dataclasses import dataclass

from warp_lattice.scene.params import Params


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
    spacing = L / n ** (1.0 / 3.0)
    if c.pace == "spacing":
        l0_step, v_eps, pad_step = c.spacing_l0_step * spacing, c.spacing_v_eps * spacing, c.spacing_pad_step * spacing
        if c.spacing_pad_stroke > 0:
            pad_step = max(pad_step, L / (2.0 * c.spacing_pad_stroke))
    else:
        l0_step = c.l0_step * L * factor
        v_eps, pad_step = c.v_eps * L * factor, params.compression.pad_step_ratio * l0_step
    return Scale(
        L=L,
        nodes=n,
        spacing=spacing,
        factor=factor,
        l0_step=l0_step,
        v_eps=v_eps,
        pad_step=pad_step,
        l0_start=c.l0_start * L,
    )
