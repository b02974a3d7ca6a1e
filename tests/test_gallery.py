"""The shape gallery: every built-in scene, at its own N and the defaults, converges, fills its envelope and keeps
every node and strut inside, before and after compression (the CPU, seed 1)."""

import warnings

import pytest

from warp_lattice.analysis.fill import fill_verdict, strut_exit_depths
from warp_lattice.analysis.rigidity import rigidity_analysis
from warp_lattice.engine.simulate import simulate
from warp_lattice.scene.registry import builtin_scenes, load_scene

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
    assert_braced(result, scene)


@pytest.mark.parametrize("name,seed", [("dumbbell", 2), ("arch", 2)])
def test_runs_that_once_failed_converge_and_fill_at_60_nodes(name, seed):
    """The dumbbell, seed 2, boiled for ever after a large jam kick while k was held at 1 (the stable-step guard,
    ``simulation.min_mean_valence``); the arch, seed 2, kept a strut along its front face across the tunnel's
    opening (the strut test's midpoint on the surface)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(name).replace(simulation={"nodes": 60, "seed": seed})
    result = simulate(scene, "cpu", handle_signals=False)
    assert result.converged, (result.phase, result.unfilled)
    for state in ("before_compression", "after_compression"):
        assert result.fill[state]["strut_exit"] <= scene.params.fill.strut_exit_max, (state, result.fill[state])


def assert_braced(result, scene):
    """The run ends as a rigid frame: 3N - 6 by the bracing's own check and by a dense SVD, every added strut one
    mechanism, and inside the envelope as the fill gate wants a strut."""
    b = result.bracing
    assert b is not None and b["rigid"] and b["rank_after"] == b["needed"] == 3 * result.nodes - 6, b
    assert b["added"] == b["mechanisms_before"]
    frame = (result.braced or result.final).lattice
    assert rigidity_analysis(frame, method="svd")["mechanisms"] == 0
    if b["added"]:
        env, s = frame.envelope, frame.lengths()[: -b["added"]].mean()
        depth = env.signed_distance(frame.positions)
        exits = strut_exit_depths(frame.positions, frame.edges[-b["added"]:], env, depth)
        assert exits.max() <= scene.params.fill.strut_exit_max * s


@pytest.mark.parametrize("name", ["cube", "torus", "capsule", "lprism", "cavity"])  # (dumbbell: above, at 100)
def test_small_lattices_of_the_gallery_end_rigid(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(name).replace(simulation={"nodes": 30})
    result = simulate(scene, "cpu", handle_signals=False)
    assert result.compressions == scene.params.compression.count
    assert_braced(result, scene)


def test_two_disjoint_bodies_share_the_nodes_by_volume_and_both_fill(tmp_path):
    """Two separate boxes (one twice the other's volume) as one envelope: the nodes are drawn by volume, no strut
    crosses the gap between them, and both fill."""
    import numpy as np
    import trimesh

    small = trimesh.creation.box(extents=(400.0, 400.0, 400.0))
    big = trimesh.creation.box(extents=(800.0, 400.0, 400.0))
    big.apply_translation((700.0, 0.0, 0.0))  # a gap of 100 between x = 200 and x = 300
    path = tmp_path / "two.obj"
    trimesh.util.concatenate([small, big]).export(path)
    (tmp_path / "two.toml").write_text('name = "two"\n[envelope]\nmesh = "two.obj"\n[simulation]\nnodes = 120\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(tmp_path / "two.toml")
        result = simulate(scene, "cpu", handle_signals=False)
    assert result.converged, (result.phase, result.unfilled)
    lat = result.states["after_compression"].lattice
    left = lat.positions[:, 0] < 250.0
    assert 25 <= left.sum() <= 55  # a third of 120 by volume, give or take the draw
    assert not (left[lat.edges[:, 0]] != left[lat.edges[:, 1]]).any(), "a strut crosses the gap"
    assert fill_verdict(result.fill["after_compression"], scene.params.fill) == []
    assert np.isfinite(lat.positions).all()
