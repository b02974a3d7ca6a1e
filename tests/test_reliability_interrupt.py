"""A real run in a subprocess, interrupted at a random moment: exit 130, a USD that usd-core re-opens, a report that
says interrupted: true with the iteration, a checkpoint of that iteration; resumed, the run ends as if never stopped."""

import json
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.engine.checkpoint import read_checkpoint

ARGS = ["run", "cube", "--nodes", "30", "--every", "50", "--checkpoint-every", "200"]


def start(folder, *extra):
    cmd = [sys.executable, "-m", "warp_lattice.cli", *ARGS, "--out", str(folder / "X.usda"), "--report",
           str(folder / "R.json"), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder)


def wait_for(path, proc, timeout=120.0):
    """Until the run is in its loop (its first checkpoint exists), or it ended."""
    end = time.monotonic() + timeout
    while not path.exists() and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.05)


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_interrupt_a_real_run(tmp_path, signum, code):
    from pxr import Usd, UsdGeom

    proc = start(tmp_path)
    wait_for(tmp_path / "X.ckpt.npz", proc)
    time.sleep(random.Random().uniform(0.0, 2.0))
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == code, err
    name = signal.Signals(signum).name
    assert f"warp-lattice: interrupted by {name} at iteration" in err and "Traceback" not in err

    report = json.loads((tmp_path / "R.json").read_text())
    assert report["interrupted"] is True and report["converged"] is False and report["iterations"] > 0
    assert report["reliability"]["interrupted_by"] == name
    assert report["final"]["iteration"] == report["iterations"]

    stage = Usd.Stage.Open(str(tmp_path / "X.usda"))
    assert stage and stage.GetDefaultPrim().GetPath() == "/Lattice"
    its = stage.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
    last = its.GetTimeSamples()[-1]
    assert its.Get(last) == report["iterations"] and stage.GetEndTimeCode() == last
    points = UsdGeom.Points(stage.GetPrimAtPath("/Lattice/Nodes")).GetPointsAttr().Get(last)
    assert len(points) == 30 and np.isfinite(np.array(points)).all()

    saved = read_checkpoint(tmp_path / "X.ckpt.npz")
    assert saved.iteration == report["iterations"] and saved.reason == "interrupt"


def test_resume_the_interrupted_run_to_the_same_end(tmp_path, capsys):
    proc = start(tmp_path)
    wait_for(tmp_path / "X.ckpt.npz", proc)
    time.sleep(random.Random().uniform(0.0, 1.0))
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == 130
    stopped = read_checkpoint(tmp_path / "X.ckpt.npz").iteration

    code = main([*ARGS, "--out", str(tmp_path / "X.usda"), "--report", str(tmp_path / "R.json"), "--resume",
                 str(tmp_path / "X.ckpt.npz"), "--export", str(tmp_path / "resumed"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "R.json").read_text())
    assert report["reliability"]["resumed_from"] == stopped and report["converged"] is True

    whole = simulate(load_scene("cube").replace(simulation={"nodes": 30}, output={"every": 50}), "cpu")
    assert report["iterations"] == whole.iterations
    assert [row["iteration"] for row in report["log"]] == [row["iteration"] for row in whole.log]
    nodes = np.loadtxt(tmp_path / "resumed" / "nodes.csv", delimiter=",", skiprows=1)
    assert np.array_equal(nodes[:, 1:4].astype(np.float32), whole.final.lattice.positions.astype(np.float32))

    from pxr import Usd

    stage = Usd.Stage.Open(str(tmp_path / "X.usda"))
    its = stage.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
    assert [its.Get(t) for t in its.GetTimeSamples()] == [row["iteration"] for row in whole.log]
