"""Iterations resident on the device (engine/resident.py, kernels/resident.py): the same lattices, logs, states,
rules and checks as the host driving each iteration, on the gallery and for batches, and the host woken for every
schedule."""

import numpy as np
import pytest
from run_helpers import same_result

from warp_lattice import load_scene, simulate
from warp_lattice.engine.simulate import CheckpointPolicy
from warp_lattice.engine.simulate_batch import simulate_batch


def scene(name, n, seed=1, iterations=6000, every=250, **extra):
    return load_scene(name).replace(simulation={"nodes": n, "seed": seed, "max_iterations": iterations},
                                    output={"every": every}, **extra)


@pytest.mark.parametrize("name, n, iterations", [("cube", 30, 40000), ("torus", 40, 8000), ("cavity", 50, 6000),
                                                 ("arch", 40, 6000), ("dumbbell", 36, 6000)])
def test_a_resident_run_is_the_run_the_host_drives(device, name, n, iterations):
    s = scene(name, n, iterations=iterations)
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert a.invariants == b.invariants and a.converged == b.converged and a.fill == b.fill
    assert a.resident_iterations == 0 and b.resident_iterations > 0.5 * b.iterations  # most ran resident


@pytest.mark.parametrize("still", [{"still_fraction": 0.1}, {"still_fraction": 0.1, "still_fraction_between": 0.4},
                                   {"still_fraction_between": 0.3}])
def test_the_still_test_runs_resident_alike(device, still):
    """``controller.still_fraction`` (and ``still_fraction_between``, the holds' and early relaxes' own, counted even
    where the measured phases take the largest move): the resident loop reads the moving nodes' count on the device
    as the host-driven loop reads it (the same run, converged and filled)."""
    s = scene("cube", 60, iterations=40000, controller={"pace": "spacing", **still})
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert b.resident_iterations > 0.5 * b.iterations and b.converged and not b.unfilled


def test_a_contracting_envelope_runs_resident_alike(device):
    s = scene("capsule", 40, iterations=5000, compression={"mode": "contract"})
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert b.press.mode == "contract" and b.resident_iterations > 0
    assert [row["inset"] for row in a.log] == [row["inset"] for row in b.log]


def test_a_batch_runs_resident_alike(device):
    cube = load_scene("cube")
    scenes = [cube.replace(simulation={"nodes": 12, "seed": 1}, compression={"count": 1}),
              cube.replace(simulation={"nodes": 30, "seed": 2, "max_iterations": 7000}, output={"every": 333}),
              scene("tetrahedron", 20, seed=4, iterations=4000),
              scene("torus", 30, seed=3, iterations=9000)]
    a = simulate_batch(scenes, device, handle_signals=False, resident=False)
    b = simulate_batch(scenes, device, handle_signals=False)
    for x, y in zip(a, b, strict=True):
        same_result(x, y)
        assert x.invariants == y.invariants and x.converged == y.converged
        assert y.resident_iterations > 0
    assert b[2].iterations == 4000 < b[0].iterations  # a world that ended early held none of the others


def test_the_host_wakes_for_every_schedule(device, tmp_path):
    """Samples at every ``every``, checks at every ``checks.every``, a checkpoint at every ``checkpoint.every``, the
    progress at every ``progress_every``: each at its exact iteration, and a resume continues the same run."""
    seen = []
    s = scene("cube", 27, iterations=3000, every=170)
    r = simulate(s, device, handle_signals=False, progress=lambda it, *_: seen.append(it), progress_every=130,
                 checkpoint=CheckpointPolicy(tmp_path / "c.npz", every=410, at_end=True))
    assert [row["iteration"] for row in r.log][:-1] == list(range(170, 3000, 170))
    assert [it for it in seen if it % 130 == 0] == list(range(130, 3001, 130))
    assert r.checkpoint_iteration == 3000 and r.resident_iterations > 1000
    plain = simulate(s, device, handle_signals=False, resident=False)
    assert r.log == plain.log
    longer = s.replace(simulation={"max_iterations": 4500})
    resumed = simulate(longer, device, handle_signals=False, resume=tmp_path / "c.npz")
    whole = simulate(longer, device, handle_signals=False, resident=False)
    assert resumed.log == whole.log
    assert np.array_equal(resumed.final.lattice.positions, whole.final.lattice.positions)


def test_the_cli_runs_resident_or_not_alike(tmp_path):
    import json

    from warp_lattice.cli import main

    reports = []
    for flag in ("on", "off"):
        path = tmp_path / f"{flag}.json"
        assert main(["run", "cube", "--nodes", "14", "--seed", "3", "--max-iterations", "4000", "--resident", flag,
                     "--report", str(path), "--quiet"]) in (0, 1)
        reports.append(json.loads(path.read_text()))
    on, off = reports
    assert on["log"] == off["log"] and on["final"] == off["final"] and on["iterations"] == off["iterations"]
    assert on["resident_iterations"] > 0 and off["resident_iterations"] == 0


def test_the_between_still_test_changes_only_what_follows_the_growth(device):
    """``still_fraction_between`` ends the holds and the relaxes before the last at their own allowance: the growth
    (measured: "before compression") is the same lattice, the rest of the run is not."""
    base = {"pace": "spacing", "still_fraction": 0.1}
    a = simulate(scene("cube", 60, iterations=40000, controller=base), device, handle_signals=False)
    b = simulate(scene("cube", 60, iterations=40000, controller={**base, "still_fraction_between": 0.4}), device,
                 handle_signals=False)
    before_a, before_b = a.states["before_compression"], b.states["before_compression"]
    assert before_a.iteration == before_b.iteration
    np.testing.assert_array_equal(before_a.lattice.positions, before_b.lattice.positions)
    assert a.converged and b.converged and a.iterations != b.iterations


def test_resident_stops_count_the_host_returns():
    """Every resident run gives the host back for at least one reason; the lists are rebuilt inside the loop (the
    rebuilds are counted, none stops it)."""
    scene = load_scene("cube").replace(simulation={"nodes": 60, "seed": 2, "max_iterations": 3000},
                                       output={"every": 1000})
    r = simulate(scene, "cpu", handle_signals=False)
    assert set(r.resident_stops) == {"due", "event", "list", "overflow"}
    assert r.resident_iterations > 0 and sum(r.resident_stops.values()) > 0
    assert r.list_builds > 0 and r.resident_stops["list"] == 0 and r.resident_iterations > 0.9 * r.iterations


def test_the_cpu_replays_a_rebuild_inside_the_loop():
    from warp_lattice.engine.resident import rebuilds_replay

    assert rebuilds_replay("cpu") is True


@pytest.mark.parametrize("name, n", [("cube", 40), ("torus", 40), ("cavity", 50)])
def test_a_list_outgrowing_its_buffer_in_the_loop_is_ended_by_the_host(device, name, n):
    """A skin wide enough that the candidates outgrow their first buffer inside the loop: the loop stops inside
    that iteration, the host grows the buffer and ends it; the same run as the host driving every iteration."""
    s = load_scene(name).replace(simulation={"nodes": n, "seed": 1, "max_iterations": 6000, "verlet_skin": 2.5},
                                 output={"every": 250})
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert a.list_builds == b.list_builds
    assert b.resident_stops["list"] > 0 and b.resident_iterations > 0.5 * b.iterations


def test_where_the_device_cannot_rebuild_in_the_loop_the_host_does(device, monkeypatch):
    """A device whose captured graphs cannot replay a grid build (older releases on the CPU): every rebuild stops the
    loop inside its iteration and the host builds the list; the same run."""
    from warp_lattice.engine import resident

    monkeypatch.setattr(resident, "rebuilds_replay", lambda d: False)
    s = scene("cube", 60, seed=2, iterations=40000)  # (a jam kick: the run after it stops inside its first iteration)
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert a.list_builds == b.list_builds and a.counters["jam_kicks"] == b.counters["jam_kicks"] > 0
    assert b.resident_stops["list"] > 0.5 * b.list_builds and b.resident_iterations > 0.5 * b.iterations


def test_a_capture_that_cannot_hold_the_rebuild_keeps_the_loop_without_it(device, monkeypatch, recwarn):
    """Where the capture of the rebuild's branches fails (a case the probe did not cover), the loop is captured
    without them: every rebuild stops it, the graphs stay on (no warning), the same run."""
    from warp_lattice.engine.resident import ResidentLoop

    def refuse(self):
        raise RuntimeError("not in a capture")

    monkeypatch.setattr(ResidentLoop, "_rebuild", refuse)
    s = scene("torus", 40, iterations=4000)
    a = simulate(s, device, handle_signals=False, resident=False)
    b = simulate(s, device, handle_signals=False)
    same_result(a, b)
    assert b.stepping == "graphs" and not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
    assert b.resident_stops["list"] > 0.5 * b.list_builds and b.resident_iterations > 0.5 * b.iterations


def test_a_loop_whose_graph_cannot_be_made_at_its_first_launch_goes_on_without_the_rebuild(device, monkeypatch):
    """A CUDA graph is instantiated at its first launch: where that fails for the loop with the rebuild's branches,
    nothing ran, and the loop goes on without them (every rebuild stops it); the same run."""
    import warp as wp

    from warp_lattice.engine import resident

    assert resident.rebuilds_replay(device)  # (the probe first: it launches a graph of its own)
    launch, failed = wp.capture_launch, []

    def first_fails(graph, *args, **kwargs):
        if not failed:
            failed.append(graph)
            raise RuntimeError("Graph creation error: a test")
        return launch(graph, *args, **kwargs)

    monkeypatch.setattr(resident.wp, "capture_launch", first_fails)
    s = scene("cube", 40, iterations=5000)
    b = simulate(s, device, handle_signals=False)
    monkeypatch.setattr(resident.wp, "capture_launch", launch)
    a = simulate(s, device, handle_signals=False, resident=False)
    same_result(a, b)
    assert failed and b.resident_stops["list"] > 0 and b.resident_iterations > 0.5 * b.iterations
