"""The compression modes: the pad where it acts sensibly, the contracting envelope over cavities and arches."""

import numpy as np
import pytest
import warp as wp
from run_helpers import respond_to_boundary

from warp_lattice.engine.compression import Press, overhang, plan_press
from warp_lattice.errors import ParamError
from warp_lattice.scene.params import CompressionParams
from warp_lattice.scene.registry import load_scene


@pytest.mark.parametrize("name", ["cube", "sphere", "torus", "dumbbell", "lprism", "cone", "slab", "tetrahedron"])
def test_auto_keeps_the_pad_where_every_part_has_room_below(name):
    press = plan_press(load_scene(name).envelope, CompressionParams())
    assert press.mode == "pad" and press.reason.startswith("auto")
    lo, hi = load_scene(name).envelope.bounds
    assert press.top == pytest.approx(hi[2]) and press.bottom == pytest.approx(0.5 * (lo[2] + hi[2]))
    assert press.heights(123.0) == (123.0, 0.0)


@pytest.mark.parametrize("name", ["cavity", "arch"])
def test_auto_contracts_over_a_cavity_or_an_arch(name):
    env = load_scene(name).envelope
    press = plan_press(env, CompressionParams())
    assert press.mode == "contract" and "ceiling" in press.reason
    # the inset is the median depth: the contracted envelope holds half of the volume
    from warp_lattice.analysis.fill import interior_samples

    depth = -env.signed_distance(interior_samples(env, 20000, 7))
    assert np.mean(depth >= press.inset_max) == pytest.approx(0.5, abs=0.02)
    assert press.heights(press.top) == (press.ceiling, 0.0)  # at rest: no inset
    assert press.heights(press.bottom) == (press.ceiling, pytest.approx(press.inset_max))


def test_the_mode_is_the_scenes_choice_and_is_checked():
    env = load_scene("cube").envelope
    assert plan_press(env, CompressionParams(mode="contract")).mode == "contract"
    assert plan_press(load_scene("cavity").envelope, CompressionParams(mode="pad")).mode == "pad"
    with pytest.raises(ParamError, match="compression.mode"):
        CompressionParams(mode="squeeze")
    assert overhang(env, 0.0) == ""  # convex: the pad always finds room


def contract(env, x, v, inset, device):
    lo, hi = env.bounds
    xw = wp.array(x.astype(np.float32), dtype=wp.vec3, device=device)
    vw = wp.array(v.astype(np.float32), dtype=wp.vec3, device=device)
    cw = wp.zeros(len(x), dtype=wp.float32, device=device)
    respond_to_boundary(env, xw, vw, cw, device, float(hi[2]), 0, float(inset))
    return x + vw.numpy().astype(np.float64), cw.numpy().astype(np.float64)


@pytest.mark.parametrize("name", ["cube", "cavity"])
def test_the_contracted_response_keeps_every_node_the_inset_deep(device, name):
    """Nodes moving anywhere end at least ``inset`` inside the surface (up to float32), those already deep enough
    move freely, and none leaves the envelope."""
    env = load_scene(name).envelope
    rng = np.random.default_rng(2)
    from warp_lattice.analysis.fill import interior_samples

    x = interior_samples(env, 3000, 3)
    v = rng.normal(0.0, 60.0, x.shape)
    inset = 80.0
    p, clearance = contract(env, x, v, inset, device)
    depth = -env.signed_distance(p)
    free = -env.signed_distance(x + v) >= inset
    assert free.sum() > 300 and np.allclose(p[free], (x + v)[free], atol=1e-3)
    assert depth.min() >= inset - 1e-2 * inset
    assert (clearance <= depth + 1e-3).all()  # the clearance stays a lower bound


def test_a_press_describes_itself():
    press = Press("contract", "why", 50.0, 0.0, 500.0)
    assert press.as_dict() == {"mode": "contract", "reason": "why", "inset_max": 50.0, "pad_bottom": None}
