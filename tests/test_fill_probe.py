"""The fill probe on the device (engine/fill_probe.py, kernels/nearest.py): its distances are a brute-force NumPy
nearest-node search's within the radius, its measures the host's (analysis/fill.py), and its verdict the host meter's
on lattices that fill and on ones that do not (pressed down, hollowed out), for one world and for several."""

import numpy as np
import pytest
import warp as wp
from fill_reference import probe_measures
from warp_lattice.kernels import nearest

from warp_lattice.analysis.fill import fill_measurements, fill_verdict
from warp_lattice.engine.neighbours import CellGrid
from warp_lattice.engine.worlds import Worlds, checked
from warp_lattice.lattice import Lattice
from warp_lattice.scene.params import FillParams
from warp_lattice.scene.registry import load_scene

SCENES = (("cube", 300), ("sphere", 200), ("torus", 250), ("arch", 220))


def _worlds(device, scenes=SCENES, settle=60):
    sc = [load_scene(name).replace(simulation={"nodes": n, "seed": 2}) for name, n in scenes]
    dev, envs = checked(sc, device)
    w = Worlds(sc, dev, envs)
    l0 = np.array([1.1 * r.scale.spacing for r in w.results])
    top = np.array([float(e.bounds[1, 2]) for e in envs])
    mv = np.zeros(len(sc))
    for _ in range(settle):
        s = w.stepper.step(l0, top, mv)
        mv = 2.0 * s.springs / w.nodes
    wp.synchronize_device(dev)
    return w


def _host_answers(w, worlds):
    xs, es = w.stepper.positions(), w.stepper.springs_now(list(worlds))
    return [w.meter(k).fills(xs[k], es[k]) for k in worlds]


def _deform(w, k, how):
    """World k's nodes pressed into their lower half ("press") or cleared from a ball in the middle ("hollow")."""
    st = w.stepper
    x = st.state.x.numpy()
    a, b = int(st.start[k]), int(st.start[k + 1])
    lo, hi = w.envelopes[k].bounds
    if how == "press":
        x[a:b, 2] = lo[2] + 0.5 * (x[a:b, 2] - lo[2])
    else:
        mid = 0.5 * (lo + hi)
        r = 0.3 * float((hi - lo).min())
        d = x[a:b] - mid
        near = np.linalg.norm(d, axis=1) < r
        x[a:b][near] = mid + r * d[near] / np.maximum(np.linalg.norm(d[near], axis=1)[:, None], 1e-9)
    st.state.x.assign(x)


def test_the_distances_are_a_brute_force_search_within_the_radius(device):
    """Random nodes of three worlds in boxes of their own, random points: the nearest node of the point's world
    where it lies within R (R between 0.2 and 3 cells), +inf otherwise; the highest node is the largest z."""
    rng = np.random.default_rng(4)
    sizes = [50, 1, 400]
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)
    x = np.concatenate([rng.uniform(-5, 5, (n, 3)) * (1 + k) for k, n in enumerate(sizes)]).astype(np.float32)
    bounds = np.array([[-5 * (1 + k)] * 3 + [5 * (1 + k)] * 3 for k in range(3)], dtype=np.float64)
    xs = wp.array(x, dtype=wp.vec3, device=device)
    found = missed = 0
    for radius in (0.2, 1.0, 3.0):
        grid = CellGrid(len(x), bounds, np.array([1.0, 2.0, radius]), device)
        grid.build(xs, wp.array(start, dtype=wp.int32, device=device))
        for w in range(3):
            pts = rng.uniform(-7, 7, (300, 3)) * (1 + w)
            out = wp.empty(len(pts), dtype=wp.float64, device=device)
            wp.launch(nearest.nearest_node, len(pts), device=device,
                      inputs=[wp.array(pts, dtype=wp.vec3d, device=device), w, radius, xs, grid.geom, grid.cell_dims,
                              grid.cell_start, grid.cell_end, grid.order, out])
            mine = x[start[w]:start[w + 1]].astype(np.float64)
            want = np.linalg.norm(pts[:, None, :] - mine[None, :, :], axis=2).min(axis=1)
            got = out.numpy()
            inside = want <= radius
            found, missed = found + int(inside.sum()), missed + int((~inside).sum())
            np.testing.assert_array_equal(got[inside], want[inside])
            assert (got[~inside] > radius).all()
            top = wp.full(1, -np.inf, dtype=wp.float32, device=device)
            wp.launch(nearest.highest_node, sizes[w], inputs=[xs, int(start[w]), top], device=device)
            assert top.numpy()[0] == x[start[w]:start[w + 1], 2].max()
    assert found > 200 and missed > 200


def test_the_probe_measures_are_the_hosts(device):
    """Four shapes, settled: the probe's coverage, void and top gap are fill_measurements' (s from the device's
    fixed-point sums: to 1e-9), and its verdicts the host meter's."""
    w = _worlds(device)
    probe_worlds = list(range(w.b))
    assert w.fills(probe_worlds) == _host_answers(w, probe_worlds)
    xs, es = w.stepper.positions(), w.stepper.springs_now()
    lengths = w.stepper.mean_lengths(probe_worlds)
    for k in probe_worlds:
        meter = w.meter(k)
        host = fill_measurements(Lattice(xs[k], es[k], w.envelopes[k]), w.envelopes[k], samples=meter.samples,
                                 coverage_radius=meter.params.coverage_radius, outside=False)
        e, s = lengths[k]
        assert e == len(es[k]) and s == pytest.approx(host["s"], rel=1e-9)
        d_s = np.linalg.norm(meter.samples.surface[:, None] - xs[k][None], axis=2).min(axis=1)
        d_i = np.linalg.norm(meter.samples.interior[:, None] - xs[k][None], axis=2).min(axis=1)
        got = probe_measures(d_s, d_i, float(xs[k][:, 2].max()), s, w.envelopes[k], meter.params)
        for key in ("coverage", "void", "top_gap"):
            assert got[key] == pytest.approx(host[key], rel=1e-8, abs=1e-12), (k, key)


@pytest.mark.parametrize("how", ["press", "hollow"])
def test_the_verdict_is_the_hosts_where_the_lattice_does_not_fill(device, how):
    """A world pressed into its lower half (a top gap) or hollowed out (a void) fails on the device as on the host;
    the others, asked with it, keep their answers; asked alone or in any order, the same."""
    w = _worlds(device)
    before = w.fills([0, 1, 2, 3])
    _deform(w, 1, how)
    _deform(w, 3, how)
    host = _host_answers(w, [0, 1, 2, 3])
    assert host[1] is False and host[3] is False
    assert w.fills([0, 1, 2, 3]) == host and w._probe.host_fallbacks == 0  # (decided on the device)
    assert w.fills([3, 0]) == [host[3], host[0]] and w.fills([2]) == [host[2]]
    assert [before[0], before[2]] == [host[0], host[2]]


def test_a_void_past_the_radius_is_left_to_the_host():
    """The void's two order statistics: both measured, the percentile; the lower past the threshold, it fails;
    the lower within it and the upper past the radius, None (measured on the host); the lower past a radius short of
    the threshold, None too."""
    p = FillParams()

    class Env:
        bounds = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 10.0]])

    d = np.full(8000, 0.5)
    got = probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p)
    assert got["void"] == 0.5 and got["coverage"] == 1.0 and got["top_gap"] == 0.0
    d[-80:] = np.inf  # 1 % past the radius: the percentile's upper statistic is one of them
    assert probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p) is None
    d[-81] = 0.9  # the lower one past void_max = 0.85: fails, whatever the upper
    got = probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p, radius=1.0)
    assert got["void"] == np.inf and fill_verdict(got, p)
    d[-81] = np.inf  # the lower past a radius of 0.8 < 0.85: it may lie below the threshold
    assert probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p, radius=0.8) is None
    assert probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p, radius=0.86)["void"] == np.inf
    d[-81] = 0.9
    d[-80:] = 1.2  # all measured: numpy's percentile
    assert probe_measures(np.zeros(10), d, 10.0, 1.0, Env, p)["void"] == np.percentile(d, 99.0)


def test_a_probe_whose_void_needs_the_host_asks_it(device, monkeypatch):
    """With R just past the coverage radius the settled lattices' void percentile lies past it: those worlds are
    measured on the host (counted), with the same answers."""
    from warp_lattice.engine import fill_probe

    w = _worlds(device)
    want = _host_answers(w, list(range(w.b)))
    assert w.fills(list(range(w.b))) == want and w._probe.host_fallbacks == 0
    monkeypatch.setattr(fill_probe, "RADIUS_FACTOR", 0.76 / 0.85)
    assert w.fills(list(range(w.b))) == want and w._probe.host_fallbacks > 0


def test_a_state_measured_with_the_devices_distances_is_the_hosts(device, monkeypatch):
    """The fill measures of the lattices now (the report's states): with the distances measured on the device they
    are the k-d tree's to the last bit, on settled lattices (the device's distances used) and a hollowed one (a
    sample past the radius: the k-d tree's)."""
    from warp_lattice.analysis import fill

    w = _worlds(device)
    _deform(w, 0, "hollow")
    used = []
    real = fill.fill_measurements
    monkeypatch.setattr(fill, "fill_measurements", lambda *a, **k: used.append(k["distances"] is not None) or real(
        *a, **k))
    snaps = w.snapshots(list(range(w.b)))
    for k in range(w.b):
        assert w.fill(k, snaps[k].lattice, now=True) == w.fill(k, snaps[k].lattice)
    assert used == [False, False] + [True, False] * 3  # (the cube hollowed: its state asked the k-d tree)


def _verdict_cases(rng, p):
    """(surface distances, interior distances with +inf past R, highest z, s, R) of many synthetic worlds: coverage
    on both sides of its minimum, the void's order statistics both below T, straddling it, both above it, the upper
    past R (the lower below or above T), one interior point, none."""
    cases = []
    for case in range(60):
        s = float(rng.uniform(0.5, 2.0))
        radius = 1.5 * max(p.coverage_radius, p.void_max) * s
        t = p.void_max * s
        ns = int(rng.integers(50, 400))
        cover = p.coverage_radius * s
        far = rng.random(ns) < [0.0, 0.01, 0.05, 0.2][case % 4]
        ds = np.where(far, rng.uniform(cover * 1.001, radius, ns), rng.uniform(0.0, cover * 0.999, ns))
        ni = [0, 1, 2, 37, 500, 1700][case % 6]
        kind = case // 6 % 5
        virtual = (ni * 0.99 + (1.0 - 0.99)) - 1.0
        low = int(np.floor(virtual)) if ni > 1 else 0
        below = min(ni, {0: ni, 1: low + 1, 2: max(low - 3, 0), 3: low + 1, 4: max(low - 3, 0)}[kind])
        di = np.concatenate([rng.uniform(0.0, t * 0.9999, below), rng.uniform(t * 1.0001, radius * 0.9999, ni - below)])
        if kind >= 3 and ni > 1:  # the upper order statistic (and all above it) past R
            di[below:] = np.inf
        rng.shuffle(di)
        top = np.float32(10.0 - float(rng.uniform(0.0, 0.5)) * s)
        cases.append((ds, di, float(top), s, radius))
    return cases


def test_the_devices_verdict_is_the_hosts_measures_verdict(device):
    """kernels/nearest.probe_verdicts against probe_measures and fill_verdict on synthetic distances (no value within
    1e-4 of a threshold: no tie), each branch of the void taken: it fills, fails or asks the host as they say."""
    p = FillParams()

    class Env:
        bounds = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 10.0]])

    cases = _verdict_cases(np.random.default_rng(12), p)
    d, asked, sr = [], [], []
    surface, interior = np.zeros(len(cases), np.int32), np.zeros(len(cases), np.int32)
    at = 0
    for k, (ds, di, _, s, radius) in enumerate(cases):
        asked.append((k, at))
        sr.append((s, radius))
        surface[k], interior[k] = len(ds), len(di)
        d.append(np.concatenate([ds, np.where(np.isinf(di), nearest.INF.value, di)]))
        at += len(ds) + len(di)
    limits = np.tile([10.0, p.coverage_radius, p.coverage_min, p.void_max, p.top_gap_max], (len(cases), 1))
    out = wp.empty(len(cases), dtype=wp.int32, device=device)
    wp.launch(nearest.probe_verdicts, len(cases), device=device, inputs=[
        wp.array(np.concatenate(d), dtype=wp.float64, device=device), wp.array(np.array(asked, np.int32),
                                                                              dtype=wp.int32, device=device),
        wp.array(np.array(sr), dtype=wp.float64, device=device), wp.array(surface, dtype=wp.int32, device=device),
        wp.array(interior, dtype=wp.int32, device=device), wp.array(limits, dtype=wp.float64, device=device),
        wp.array(np.array([c[2] for c in cases], np.float32), dtype=wp.float32, device=device), out])
    seen = set()
    for k, (ds, di, top, s, radius) in enumerate(zip(*zip(*cases, strict=True), strict=True)):
        m = probe_measures(ds, di, top, s, Env, p, radius)
        want = nearest.ASK_HOST if m is None else (nearest.FAILS if fill_verdict(m, p) else nearest.FILLS)
        assert out.numpy()[k] == want, (k, m)
        seen.add(want if m is None else (want, np.isfinite(m["void"]), m["void"] <= p.void_max))
    assert nearest.ASK_HOST in seen and len(seen) >= 5, seen
