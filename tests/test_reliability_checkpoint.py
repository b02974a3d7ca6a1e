"""Checkpoints and resume: the full state, written atomically; a resumed run on the CPU is bit-identical to an
uninterrupted one; a checkpoint of another run is refused with one line."""

import json
import os
import signal
import threading

import numpy as np
import pytest
from reference_controller import ReferenceController
from run_helpers import cube, same_result

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.engine.checkpoint import (
    capture_controller,
    read_checkpoint,
    restore_controller,
    write_checkpoint,
)
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.resume_checks import check_resumable
from warp_lattice.engine.simulate import CheckpointPolicy
from warp_lattice.errors import CheckpointError
from warp_lattice.record.usd import UsdRecorder


@pytest.fixture(scope="module")
def uninterrupted():
    return simulate(cube(), "cpu")


def test_resume_is_bit_identical_on_cpu(tmp_path, uninterrupted):
    path = tmp_path / "c.npz"
    first = simulate(cube(iterations=1500), "cpu", checkpoint=CheckpointPolicy(path, every=1500))
    assert first.checkpoint == str(path) and first.checkpoint_iteration == 1500
    resumed = simulate(cube(), "cpu", resume=path)
    assert resumed.resumed_from == 1500
    same_result(uninterrupted, resumed)


@pytest.mark.parametrize("graph", [False, True])
def test_a_flat_candidate_list_of_an_older_checkpoint_resumes(tmp_path, uninterrupted, graph):
    """Checkpoints written before the (S, N) candidate layout hold the list flat, (S * N,): resumed the same."""
    path = tmp_path / "c.npz"
    simulate(cube(iterations=700), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    saved = read_checkpoint(path)
    cand = saved.state_arrays["candidates"]
    assert cand.ndim == 2 and cand.shape[0] > 1
    saved.state_arrays["candidates"] = cand.reshape(-1)
    write_checkpoint(path, saved)
    same_result(uninterrupted, simulate(cube(), "cpu", resume=path, graph=graph))


@pytest.mark.parametrize("scene,n,total,cut,simulation", [
    ("cube", 8, 40015, 10003, {}),  # cut at the first equilibrium, then three compressions
    ("tetrahedron", 20, 4000, 1999, {"reorder_every": 0}),
    ("torus", 40, 2000, 999, {"verlet_skin": 0.0}),
    ("lprism", 40, 3000, 1499, {}),  # the strut test's decisions (cut) saved with the candidate list
    ("dumbbell", 30, 3000, 1500, {"verlet_skin": 0.1}),
])
def test_resume_across_phases_and_list_settings(tmp_path, scene, n, total, cut, simulation):
    base = load_scene(scene).replace(simulation={"nodes": n, **simulation}, output={"every": 1000})
    whole = simulate(base.replace(simulation={"max_iterations": total}), "cpu")
    path = tmp_path / "c.npz"
    simulate(base.replace(simulation={"max_iterations": cut}), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    resumed = simulate(base.replace(simulation={"max_iterations": total}), "cpu", resume=path)
    same_result(whole, resumed)


def test_resume_on_the_device(device, tmp_path):
    """On CUDA (atomics in other orders) only closeness is promised; the run must continue from the saved state."""
    path = tmp_path / "c.npz"
    simulate(cube(n=20, iterations=400), device, checkpoint=CheckpointPolicy(path, at_end=True))
    saved = read_checkpoint(path)
    resumed = simulate(cube(n=20, iterations=800), device, resume=path)
    assert saved.iteration == 400 and resumed.iterations == 800 and resumed.resumed_from == 400
    assert np.isfinite(resumed.final.lattice.positions).all()


def test_checkpoint_holds_the_full_state(tmp_path):
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=12000, every=4000), "cpu", checkpoint=CheckpointPolicy(path, every=12000))
    c = read_checkpoint(path)
    assert c.iteration == 12000 and c.nodes == 8 and c.reason == "periodic"
    for name in ("x", "v", "clearance", "ids"):
        assert len(c.state_arrays[name]) == 8, name
    ctrl = c.controller
    for name in ("phase", "l0", "pad", "compressions", "lowered", "l0_before", "iteration", "counters",
                 "_window_raises", "_window_lowers", "_window_l0", "_kick_level", "key", "draws"):
        assert name in ctrl, name
    assert ctrl["key"] == stream_key(1) and ctrl["draws"] >= 0 and ctrl["phase"] != "grow"
    assert "before_compression" in c.snapshots and c.snapshots["before_compression"]["positions"].shape == (8, 3)
    assert [row["iteration"] for row in c.log] == [4000, 8000, 12000]
    assert c.mean_valence > 0 and c.wall_time_s > 0


def test_controller_round_trip_includes_the_draws():
    from warp_lattice.scene.params import CompressionParams, ControllerParams, Params
    from warp_lattice.scene.scale import run_scale

    scale = run_scale(Params(), 1e9)
    a = ReferenceController(ControllerParams(), CompressionParams(), scale, 500.0, 0.0, stream_key(5))
    a.l0, a._window_raises, a.draws = 123.5, 7, 17
    saved = json.loads(json.dumps(capture_controller(a)))
    b = ReferenceController(ControllerParams(), CompressionParams(), scale, 500.0, 0.0, stream_key(0))
    restore_controller(b, saved)
    assert b.l0 == 123.5 and b._window_raises == 7 and (b.key, b.draws) == (stream_key(5), 17)


def test_write_is_atomic(tmp_path, monkeypatch):
    """A failure half-way leaves the previous checkpoint intact and no temporary file behind."""
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    before = path.read_bytes()
    c = read_checkpoint(path)

    def broken_savez(fh, **arrays):
        fh.write(b"PK half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        write_checkpoint(path, c)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["c.npz"]


def test_another_run_is_refused(tmp_path):
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    check_resumable(c, cube(n=8, iterations=5000, every=7))  # max_iterations and every may change
    with pytest.raises(CheckpointError, match=r"simulation.nodes = 8, this run has 9"):
        check_resumable(c, cube(n=9), path)
    with pytest.raises(CheckpointError, match="envelope.primitive = 'box', this run has 'sphere'"):
        check_resumable(c, load_scene("sphere").replace(simulation={"nodes": 8}, output={"every": 250}))
    c.envelope_digest = "0" * 64  # the same parameters, another mesh file
    with pytest.raises(CheckpointError, match="another envelope"):
        check_resumable(c, cube(n=8))


def test_a_parameter_changed_since_the_checkpoint_names_the_value_to_resume_with(tmp_path):
    """A run of the old fast preset (rule 12 off) resumed under the new one: one line naming the parameter, both
    values, and the --set that resumes it; with that --set it resumes."""
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100).replace(controller={"refill_settled_check": False}), "cpu",
             checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    with pytest.raises(CheckpointError, match=r"controller.refill_settled_check = False, this run has True: .*"
                                              r"\(--set controller.refill_settled_check=false\)$"):
        check_resumable(c, cube(n=8).replace(controller={"refill_settled_check": True}))
    check_resumable(c, cube(n=8).replace(controller={"refill_settled_check": False}))


def test_a_checkpoint_from_before_newer_parameters(tmp_path):
    """A checkpoint that predates the bracing ([structure]: after the loop) or the pace (its default is the old
    behaviour) resumes; one that predates a parameter of the iterations does not, nor a pace off its default."""
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    c.params.pop("structure")
    for key in ("pace", "spacing_l0_step", "spacing_v_eps", "spacing_pad_step", "refill_settled_check"):
        c.params["controller"].pop(key)
    check_resumable(c, cube(n=8))
    check_resumable(c, cube(n=8).replace(structure={"brace": False}))  # the bracing comes after the loop
    with pytest.raises(CheckpointError, match="predates the parameter controller.pace"):
        check_resumable(c, cube(n=8).replace(controller={"pace": "spacing"}))
    with pytest.raises(CheckpointError, match="predates the parameter controller.refill_settled_check"):
        check_resumable(c, cube(n=8).replace(controller={"refill_settled_check": True}))
    c.params["controller"].pop("refill")
    with pytest.raises(CheckpointError, match="predates the parameter controller.refill"):
        check_resumable(c, cube(n=8))


@pytest.mark.parametrize("section,key,older,toml,state,counters", [
    ("controller", "jam_let_be_level", 0, "0", ("let_be_below",), ()),  # rule 7: a jam the kicks do not free
    ("controller", "grow_refill_cap", 0, "0", ("grow_refill_from",), ("grow_fill_checks",)),  # rule 8
    ("controller", "refill_past_band", False, "false", ("refill_above",), ("refill_past_band",)),  # rule 9 (TOML)
    ("simulation", "strut_fade", 1.0, "1.0", (), ()),  # the strut test's fade
])
def test_a_checkpoint_from_before_a_rule_resumes_with_its_behaviour(tmp_path, section, key, older, toml, state,
                                                                    counters):
    """A parameter that changed the behaviour when it came: a checkpoint that predates it (and the controller state
    and counters that came with it) resumes only where the run sets it to the behaviour it was written with, and the
    refusal says how, as --set reads it."""
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    c.params[section].pop(key)
    for name in state:
        c.controller.pop(name)
    for name in counters:
        c.controller["counters"].pop(name)
    with pytest.raises(CheckpointError, match=rf"predates the parameter {section}.{key}: .* unless this "
                                              rf"run sets it .* \(--set {section}.{key}={toml}\)"):
        check_resumable(c, cube(n=8))
    check_resumable(c, cube(n=8).replace(**{section: {key: older}}))


def test_cli_refuses_a_mismatched_resume(tmp_path, capsys):
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    code = main(["run", "cube", "--nodes", "9", "--resume", str(path), "--quiet"])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and "simulation.nodes = 8, this run has 9" in err[0]


def test_a_finished_run_cannot_be_resumed(tmp_path):
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    c = read_checkpoint(path)
    c.controller["phase"] = "done"
    write_checkpoint(path, c)
    with pytest.raises(CheckpointError, match="finished run"):
        simulate(cube(n=8), "cpu", resume=path)


def test_a_resume_at_its_limit_is_refused_before_anything_is_written(tmp_path, capsys):
    """A run saved at its guard, resumed with the same limit, would do nothing and rewrite its files as unfinished:
    one line names the checkpoint's iteration and the limit (exit 2), and the files stay as they were."""
    usd, ckpt = tmp_path / "c.usdc", tmp_path / "c.ckpt.npz"
    args = ["run", "cube", "--nodes", "30", "--max-iterations", "500", "--out", str(usd), "--checkpoint", str(ckpt),
            "--quiet"]
    assert main(args) == 1 and ckpt.is_file()
    capsys.readouterr()
    before = usd.read_bytes()
    assert main([*args, "--resume", str(ckpt)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "is at iteration 500, this run's limit is 500" in err[0] and "--max-iterations" in err[0]
    assert usd.read_bytes() == before
    assert main(["run", "cube", "--nodes", "30", "--max-iterations", "700", "--out", str(usd), "--checkpoint",
                 str(ckpt), "--resume", str(ckpt), "--quiet"]) == 1  # a larger limit goes on (to 700)
    assert read_checkpoint(ckpt).iteration == 700


# --- interrupts ----------------------------------------------------------------------------------------------------


def signal_at(iteration: int, *signums):
    def progress(it, ctrl, stats):
        if it == iteration:
            for s in signums:
                os.kill(os.getpid(), s)

    return progress


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_finishes_the_iteration_and_saves(tmp_path, signum):
    previous = signal.getsignal(signum)
    path = tmp_path / "c.npz"
    r = simulate(cube(n=20, iterations=5000), "cpu", progress=signal_at(600, signum), progress_every=200,
                 checkpoint=CheckpointPolicy(path))
    assert r.interrupted and r.interrupted_by == signal.Signals(signum).name and r.iterations == 600
    assert r.final.iteration == 600 and r.checkpoint_iteration == 600 and read_checkpoint(path).reason == "interrupt"
    assert signal.getsignal(signum) is previous  # handlers restored


def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, uninterrupted):
    path = tmp_path / "c.npz"
    simulate(cube(), "cpu", progress=signal_at(1800, signal.SIGINT), checkpoint=CheckpointPolicy(path))
    same_result(uninterrupted, simulate(cube(), "cpu", resume=path))


def test_a_second_signal_stops_at_once(tmp_path):
    """The second Ctrl-C raises KeyboardInterrupt inside the iteration: no checkpoint of a torn state."""
    path = tmp_path / "c.npz"
    r = simulate(cube(n=20, iterations=5000), "cpu", progress=signal_at(400, signal.SIGINT, signal.SIGINT),
                 checkpoint=CheckpointPolicy(path))
    assert r.interrupted and r.interrupted_by == "KeyboardInterrupt" and not path.exists()


def test_outside_the_main_thread_no_handler_is_installed():
    box = {}
    before = signal.getsignal(signal.SIGINT)
    worker = threading.Thread(target=lambda: box.update(r=simulate(cube(n=8, iterations=200), "cpu")))
    worker.start()
    worker.join()
    assert box["r"].iterations == 200 and signal.getsignal(signal.SIGINT) is before


def test_resumed_usd_continues_the_file(tmp_path, uninterrupted):
    """Samples up to the checkpoint are kept from the interrupted run's USD, the rest appended: one timeline."""
    from pxr import Usd

    from warp_lattice.record.usd_resume import AppendingUsdRecorder

    usd, path = tmp_path / "a.usda", tmp_path / "c.npz"
    simulate(cube(), "cpu", [UsdRecorder(usd)], progress=signal_at(1600, signal.SIGTERM),
             checkpoint=CheckpointPolicy(path))
    resumed = simulate(cube(), "cpu", [AppendingUsdRecorder.for_checkpoint(usd, read_checkpoint(path))], resume=path)
    stage = Usd.Stage.Open(str(usd))
    its = stage.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
    times = its.GetTimeSamples()
    assert [its.Get(t) for t in times] == [row["iteration"] for row in uninterrupted.log]
    assert times == [float(k) for k in range(len(times))] and stage.GetEndTimeCode() == times[-1]
    points = np.array(stage.GetPrimAtPath("/Lattice/Nodes").GetAttribute("points").Get(times[-1]))
    assert np.array_equal(points, resumed.final.lattice.positions.astype(np.float32))
    fresh = tmp_path / "b.usda"  # every attribute declared as the uninterrupted run's file declares it
    simulate(cube(), "cpu", [UsdRecorder(fresh)])
    whole = Usd.Stage.Open(str(fresh))
    for prim in whole.Traverse():
        for attr in prim.GetAttributes():
            again = stage.GetPrimAtPath(prim.GetPath()).GetAttribute(attr.GetName())
            assert again and again.IsCustom() == attr.IsCustom(), attr.GetPath()
            assert again.GetVariability() == attr.GetVariability(), attr.GetPath()


def test_resume_does_not_sample_initial_positions(tmp_path, monkeypatch):
    import sys

    sim_module = sys.modules["warp_lattice.engine.worlds"]  # where a run draws its initial positions
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))

    def no_sampling(*args, **kwargs):
        raise AssertionError("a resumed run must not sample initial positions")

    monkeypatch.setattr(sim_module, "sample_inside", no_sampling)
    resumed = simulate(cube(n=8, iterations=200), "cpu", resume=path)
    assert resumed.resumed_from == 100 and resumed.iterations == 200


def test_a_checkpoint_of_the_generator_draws_is_refused_in_one_line(tmp_path):
    """Format 1 held a NumPy Generator's state: the counter-based draws cannot continue it exactly."""
    path = tmp_path / "c.npz"
    simulate(cube(n=8, iterations=100), "cpu", checkpoint=CheckpointPolicy(path, at_end=True))
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes().decode())
    meta["version"] = 1
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    with pytest.raises(CheckpointError) as info:
        read_checkpoint(old)
    msg = str(info.value)
    assert "has version 1" in msg and "counter-based" in msg and "rerun" in msg and "\n" not in msg
