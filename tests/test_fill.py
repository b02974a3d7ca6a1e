"""The fill measures: a lattice that fills its envelope passes, a squashed one, one with a hole, nodes or struts
outside each fail with the reason."""

import numpy as np
import pytest

from warp_lattice.analysis.fill import FillSamples, fill_measurements, fill_verdict, strut_exit_depths
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import primitive_envelope
from warp_lattice.scene.params import FillParams
from warp_lattice.scene.registry import load_scene

BOX = primitive_envelope("box", 1000.0)


def grid_lattice(k: int = 6, lo=(-500, -500, -500), hi=(500, 500, 500)) -> Lattice:
    """A k x k x k simple-cubic grid spanning [lo, hi] (nodes on the faces), struts between nearest neighbours."""
    axes = [np.linspace(a, b, k) for a, b in zip(lo, hi, strict=True)]
    p = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    idx = np.arange(k**3).reshape(k, k, k)
    edges = np.concatenate([np.stack([idx[:-1].ravel(), idx[1:].ravel()], 1),
                            np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
                            np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()], 1)])
    return Lattice(p, edges, BOX)


@pytest.fixture(scope="module")
def samples():
    return FillSamples.draw(BOX, 3000, 6000)


def test_a_grid_that_fills_the_box_passes(samples):
    f = fill_measurements(grid_lattice(), samples=samples)
    assert f["available"] and f["s"] == pytest.approx(200.0)
    assert f["coverage"] == 1.0 and f["top_gap"] == pytest.approx(0.0, abs=1e-9)
    assert 0.5 < f["void"] < 0.85 and f["nodes_outside"] == 0 and f["struts_outside"] == 0
    assert f["on_surface"] == pytest.approx(1 - 4**3 / 6**3, abs=1e-9)
    assert fill_verdict(f, FillParams()) == []


def test_a_lattice_squashed_into_the_lower_half_fails_on_top_gap_coverage_and_void(samples):
    f = fill_measurements(grid_lattice(lo=(-500, -500, -500), hi=(500, 500, 0)), samples=samples)
    assert f["top_gap"] == pytest.approx(500.0 / f["s"])
    assert f["coverage"] < 0.8 and f["void"] > 0.85
    why = fill_verdict(f, FillParams())
    assert any("top gap" in w for w in why) and any("coverage" in w for w in why) and any("void" in w for w in why)


def test_a_hole_in_the_lattice_shows_as_void(samples):
    lat = grid_lattice(k=9)
    keep = np.linalg.norm(lat.positions, axis=1) > 300.0  # an empty ball of radius 300 at the centre
    index = -np.ones(len(keep), dtype=np.int64)
    index[keep] = np.arange(keep.sum())
    edges = lat.edges[keep[lat.edges].all(axis=1)]
    holed = Lattice(lat.positions[keep], index[edges], BOX)
    assert fill_measurements(lat, samples=samples)["void"] < 0.85
    f = fill_measurements(holed, samples=samples)
    assert f["void_max"] * f["s"] > 250.0 and f["void"] > 0.85
    assert any("void" in w for w in fill_verdict(f, FillParams()))


def test_nodes_and_struts_outside_are_counted_with_their_depth(samples):
    lat = grid_lattice()
    p = lat.positions.copy()
    p[0] = [-560.0, -500.0, -500.0]  # a corner node 60 units outside
    f = fill_measurements(Lattice(p, lat.edges, BOX), samples=samples)
    assert f["nodes_outside"] == 1 and f["node_exit"] * f["s"] == pytest.approx(60.0, rel=1e-3)
    assert f["struts_outside"] >= 1 and f["strut_exit"] * f["s"] == pytest.approx(60.0, rel=1e-3)
    assert any("outside" in w for w in fill_verdict(f, FillParams()))


def test_a_strut_through_a_cavity_is_measured_at_its_deepest():
    env = load_scene("cavity").envelope
    a, b = np.array([[-250.0, 0.0, 0.0]]), np.array([[250.0, 0.0, 0.0]])  # through the middle of the cavity
    p = np.concatenate([a, b])
    depth = env.signed_distance(p)
    exits = strut_exit_depths(p, np.array([[0, 1]]), env, depth, samples=101)
    assert exits[0] == pytest.approx(200.0, abs=1.0)  # the cavity's centre is 200 from its walls
    beside = np.array([[-250.0, 300.0, 0.0], [250.0, 300.0, 0.0]])  # above the cavity, in the solid
    assert strut_exit_depths(beside, np.array([[0, 1]]), env, env.signed_distance(beside))[0] == 0.0


def test_fill_needs_an_envelope_and_nodes():
    assert fill_measurements(Lattice(np.zeros((3, 3)), np.zeros((0, 2)))) == {"available": False,
                                                                               "reason": "no envelope"}
    assert fill_measurements(Lattice(np.zeros((0, 3)), np.zeros((0, 2)), BOX))["available"] is False


@pytest.mark.parametrize("name", ["torus", "cavity", "arch"])
def test_the_struts_left_unsampled_are_those_that_cannot_leave(name):
    """Every strut between random points of a concave envelope (inside and a little outside): the depths equal a
    reference that samples every strut alike (the two-ball bound only skips struts whose samples all lie inside)."""
    env = load_scene(name).envelope
    rng = np.random.default_rng(3)
    lo, hi = env.bounds
    p = lo + rng.random((400, 3)) * (hi - lo)
    pairs = rng.integers(0, len(p), (3000, 2))
    d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    edges = pairs[(d > 0) & (d < 0.3 * float(np.linalg.norm(hi - lo)))]
    depth = env.signed_distance(p)
    got = strut_exit_depths(p, edges, env, depth, samples=17)
    a, b = p[edges[:, 0]], p[edges[:, 1]]
    w = np.linspace(0.0, 1.0, 17)
    pts = a[:, None, :] + w[None, :, None] * (b - a)[:, None, :]
    want = np.maximum(env.signed_distance(pts.reshape(-1, 3)).reshape(len(edges), 17).max(axis=1), 0.0)
    np.testing.assert_array_equal(got, want)
    assert (want > 0).any() and (want == 0).any()


def test_the_queries_on_one_core_or_on_all_give_the_same_measures(samples, monkeypatch):
    """Small lattices query the nearest nodes on one core (threads cost more there), large ones on all: the same
    distances either way (a jittered grid, so that no distance ties)."""
    import warp_lattice.analysis.fill as fill

    lat = grid_lattice(9)
    lat = Lattice(lat.positions + np.random.default_rng(5).normal(0.0, 10.0, lat.positions.shape), lat.edges, BOX)
    assert lat.n_nodes < fill.PARALLEL_QUERY_NODES
    one = fill_measurements(lat, samples=samples)
    monkeypatch.setattr(fill, "PARALLEL_QUERY_NODES", 0)
    assert fill_measurements(lat, samples=samples) == one
