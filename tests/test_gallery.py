"""The shape gallery: every built-in scene, at its own N and the defaults, converges, fills its envelope and keeps
every node and strut inside, before and after compression (the CPU, seed 1)."""

import warnings

import pytest

from warp_lattice.analysis.fill import fill_verdict
from warp_lattice.scene import builtin_scenes, load_scene
from warp_lattice.simulate import simulate

pytestmark = pytest.mark.slow

COMPRESSION = {"arch": "contract", "cavity": "contract"}
"""Where ``compression.mode = auto`` must choose the contracting envelope (the others keep the pad)."""


@pytest.mark.parametrize("name", sorted(builtin_scenes()))
def test_every_scene_converges_fills_and_stays_inside(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the cavity's two shells are announced
        scene = load_scene(name)
    result = simulate(scene, "cpu", handle_signals=False)
    assert result.converged, (result.phase, result.unfilled)
    assert result.press.mode == COMPRESSION.get(name, "pad")
    thresholds = scene.params.fill
    for state in ("before_compression", "after_compression"):
        f = result.fill[state]
        assert fill_verdict(f, thresholds) == [], (state, f)
        assert f["nodes_outside"] == 0 and f["strut_exit"] <= thresholds.strut_exit_max, (state, f)
        assert f["coverage"] >= thresholds.coverage_min and f["top_gap"] <= thresholds.top_gap_max, (state, f)
    assert result.fill["final"] == result.fill["after_compression"]
