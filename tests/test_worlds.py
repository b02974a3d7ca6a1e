"""Many worlds in one launch: a world's iteration is bit-identical to the same lattice alone; worlds never interact."""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import forces

from warp_lattice.engine.iteration import StepConstants, sample_inside
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper, WorldSpec
from warp_lattice.errors import ParamError
from warp_lattice.scene.envelope import primitive_envelope

BOX = primitive_envelope("box", 1000.0)
SPHERE = primitive_envelope("sphere", 500.0)


def _constants(n: int, envelope) -> StepConstants:
    return StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, envelope.volume ** (1 / 3) / n ** (1 / 3))


def _schedule(it: int, n: int, scale: float) -> tuple[float, float]:
    """(l0, pad height): l0 grows, then the pad comes down from 500 (the box's top)."""
    l0 = scale * min(2.0 + 0.8 * it, 900.0 / n ** (1 / 3))
    return l0, 500.0 - max(0, it - 180) * 1.5


def _alone(device, positions, envelope, n, scale, iterations, kick_at, kick):
    st = Stepper.one(LatticeState(positions, device, 8 * n), envelope, _constants(n, envelope))
    mv, stats = 0.0, []
    for it in range(iterations):
        l0, pad = _schedule(it, n, scale)
        s = st.step_one(l0, pad, mv)
        mv = 2.0 * s.springs / n
        stats.append((s.springs, s.min_valence, s.max_valence, s.below, s.above, np.float32(s.max_speed)))
        if it == kick_at and kick[0] > 0:
            st.kick(*kick)
    return st.state.positions(), st.springs_of_one(), stats


@pytest.mark.parametrize("graph", [True, False], ids=["graph", "launches"])
def test_world_is_bit_identical_to_the_same_lattice_alone(device, graph):
    """Three worlds (two envelopes, different N, l0, kicks): each equals its single-world run, every iteration,
    with the iteration replayed from captured graphs or launched one kernel at a time."""
    worlds = [(BOX, 90, 1.0, (3.0, 77)), (SPHERE, 50, 0.8, (0.0, 0)), (BOX, 120, 0.9, (1.5, 5))]
    positions = [sample_inside(env, n, np.random.default_rng(10 + k), device) for k, (env, n, _, _) in
                 enumerate(worlds)]
    specs = [WorldSpec(p, env, _constants(n, env)) for p, (env, n, _, _) in zip(positions, worlds, strict=True)]
    ws = Stepper(specs, device, edge_capacity=2000, reorder_every=3, graph=graph)
    sizes = np.array([n for _, n, _, _ in worlds])
    mv = np.zeros(3)
    iterations, kick_at = 260, 120
    batch_stats = []
    for it in range(iterations):
        sched = [_schedule(it, n, sc) for _, n, sc, _ in worlds]
        s = ws.step(np.array([a for a, _ in sched]), np.array([b for _, b in sched]), mv)
        mv = 2.0 * s.springs / sizes
        batch_stats.append(s)
        if it == kick_at:
            ws.kick(np.array([k[0] for *_, k in worlds]), np.array([k[1] for *_, k in worlds]))
    xs, es = ws.positions(), ws.springs_now()
    assert ws.list_builds > 5 and ws.reorders > 1
    for w, (env, n, scale, kick) in enumerate(worlds):
        x, e, stats = _alone(device, positions[w], env, n, scale, iterations, kick_at, kick)
        assert np.array_equal(xs[w], x), f"world {w}: positions differ by {np.abs(xs[w] - x).max()}"
        assert np.array_equal(es[w], e) and len(e) > n
        for it, ref in enumerate(stats):
            s = batch_stats[it]
            got = (s.springs[w], s.min_valence[w], s.max_valence[w], s.below[w], s.above[w], np.float32(s.max_speed[w]))
            assert got == ref, (w, it)


def test_finished_world_stops_while_the_others_go_on(device):
    specs = [WorldSpec(sample_inside(BOX, n, np.random.default_rng(n), device), BOX, _constants(n, BOX))
             for n in (40, 60)]
    ws = Stepper(specs, device, edge_capacity=1000)
    mv = np.zeros(2)
    for it in range(60):
        mv = 2.0 * ws.step(np.full(2, 2.0 + 3 * it), np.full(2, 500.0), mv).springs / np.array([40, 60])
    ws.finish(0)
    before = ws.positions()
    for it in range(60, 120):
        s = ws.step(np.full(2, 2.0 + 3 * it), np.full(2, 500.0), mv)
        mv = 2.0 * s.springs / np.array([40, 60])
    after = ws.positions()
    assert np.array_equal(before[0], after[0])
    assert not np.array_equal(before[1], after[1])
    assert s.max_speed[0] == 0.0 and s.max_speed[1] > 0.0


def test_gather_force_sum_does_not_depend_on_candidate_order(device):
    """Fixed-point sums: reversing every node's candidate list leaves the velocities bit-identical."""
    n = 300
    x = sample_inside(BOX, n, np.random.default_rng(3), device)
    st = Stepper.one(LatticeState(x, device, 4 * n), BOX, _constants(n, BOX), graph=False)
    l0 = 160.0
    st._set_inputs(np.array([l0]), np.array([500.0]), np.array([7.0]), 0.0)
    st._predict()
    st.ensure_list()
    s = st.state

    def gather():
        wp.launch(forces.gather, n, inputs=[s.t, s.candidates, s.candidate_count, st.start_dev, st.active, st.wf,
                                            st.geometry.force_scale, s.v, s.valence, 0, s.cut], device=device)

    v0 = s.v.numpy().copy()
    gather()
    v_ref = s.v.numpy().copy()
    counts = s.candidate_count.numpy()
    cand = s.candidates.numpy().copy()
    assert cand.shape == (s.candidate_slots, n)
    assert counts.max() > 4
    for i in range(n):
        cand[:counts[i], i] = cand[:counts[i], i][::-1]
    s.candidates.assign(cand)
    s.v.assign(v0)
    gather()
    assert np.array_equal(s.v.numpy(), v_ref)


def test_worlds_must_share_the_inside_test():
    a = WorldSpec(np.zeros((2, 3)), BOX, StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0, sign_mode=0))
    b = WorldSpec(np.zeros((2, 3)), BOX, StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, 100.0, sign_mode=1))
    with pytest.raises(ParamError, match="sign_mode"):
        Stepper([a, b], "cpu", 10)
    with pytest.raises(ParamError, match="at least one world"):
        Stepper([], "cpu", 10)


def test_grouped_grid_isolates_worlds(device):
    """Two worlds with the same positions: no spring between them (each has exactly the single world's springs)."""
    x = sample_inside(BOX, 80, np.random.default_rng(4), device)
    specs = [WorldSpec(x, BOX, _constants(80, BOX))] * 2
    ws = Stepper(specs, device, edge_capacity=2000)
    s = ws.step(np.full(2, 200.0), np.full(2, 500.0), np.zeros(2))
    e = ws.springs_now()
    assert np.array_equal(e[0], e[1]) and len(e[0]) == s.springs[0] == s.springs[1]
    assert wp.get_device(device) == ws.device


def test_the_springs_of_some_worlds_are_theirs_alone(device):
    """A host view of a few worlds' springs (a probe's, a sample's) gives each of them what the view of all gives,
    and nothing for the others: against the springs of every world, and of a finished one."""
    rng = np.random.default_rng(8)
    sizes = (40, 70, 25, 55)
    specs = [WorldSpec(sample_inside(BOX, n, rng, device), BOX, _constants(n, BOX)) for n in sizes]
    ws = Stepper(specs, device, edge_capacity=64)
    for _ in range(3):
        ws.step(np.full(4, 200.0), np.full(4, 500.0), np.zeros(4))
    every = ws.springs_now()
    assert all(len(e) for e in every) and ws.state.edge_capacity >= sum(len(e) for e in every)
    for worlds in ([1], [0, 3], [2, 1], []):
        some = ws.springs_now(worlds)
        for w in range(4):
            assert np.array_equal(some[w], every[w] if w in worlds else np.zeros((0, 2), np.int32)), (worlds, w)
            assert some[w].dtype == np.int32 and some[w].shape[1:] == (2,)
    ws.finish(3)
    assert len(ws.springs_now([3])[3]) == 0 and np.array_equal(ws.springs_now([0, 3])[0], every[0])
    one = Stepper(specs[:1], device, edge_capacity=64)
    one.step(np.full(1, 200.0), np.full(1, 500.0), np.zeros(1))
    assert len(one.springs_now([0])[0]) == len(one.springs_now()[0]) > 0 and len(one.springs_now([])[0]) == 0


def test_a_failed_capture_falls_back_to_launches(monkeypatch):
    x = sample_inside(BOX, 50, np.random.default_rng(6), "cpu")
    ref = Stepper([WorldSpec(x, BOX, _constants(50, BOX))], "cpu", edge_capacity=500, graph=False)
    ws = Stepper([WorldSpec(x, BOX, _constants(50, BOX))], "cpu", edge_capacity=500)

    def refuse(*_a, **_k):
        raise RuntimeError("capture not supported here")

    monkeypatch.setattr(wp, "capture_begin", refuse)
    mv = np.zeros(1)
    with pytest.warns(RuntimeWarning, match="graph capture failed"):
        for it in range(40):
            a = ref.step(np.full(1, 2.0 + 4 * it), np.full(1, 500.0), mv)
            b = ws.step(np.full(1, 2.0 + 4 * it), np.full(1, 500.0), mv)
            mv = 2.0 * a.springs / 50
    assert not ws.graph and np.array_equal(ref.positions()[0], ws.positions()[0]) and a.springs[0] == b.springs[0]


def test_step_one_is_step_for_one_world(device):
    """The scalar one-world step gives what the (B,)-array step gives, iteration by iteration (list rebuilds too)."""
    n = 120
    x = sample_inside(BOX, n, np.random.default_rng(5), device)
    spec = WorldSpec(x, BOX, _constants(n, BOX))
    a = Stepper([spec], device, 16 * n, reorder_every=1)
    b = Stepper([spec], device, 16 * n, reorder_every=1)
    mv = 0.0
    for it in range(300):
        l0 = 40.0 + 0.5 * it
        w = a.step(np.array([l0]), np.array([1000.0]), np.array([mv]))
        one = b.step_one(l0, 1000.0, mv)
        assert one == w.of(0, (3, 12))
        mv = 2.0 * one.springs / n
    assert a.list_builds == b.list_builds > 1
    assert np.array_equal(a.positions()[0], b.positions()[0])
    with pytest.raises(ParamError, match="one world"):
        Stepper([spec, spec], device, 32 * n).step_one(40.0, 1000.0, 0.0)
