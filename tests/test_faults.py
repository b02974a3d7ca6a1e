"""The fault corpus: faults during writes, resumes and start-up, each with its exit status, its one line and the files
it must leave. Nothing computed is lost, nothing ends in a traceback.

Small runs (the cube with 8 or 27 nodes, a few thousand iterations). Real faults where a test can make them (a
file-size limit, ``ulimit -f``, in a subprocess; FIFOs; kill -9; signals to a real process); a folder that becomes
read-only mid-run is simulated in-process where the tests run as root (root writes into a read-only folder).
"""

import json
import os
import resource
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from warp_lattice.cli import main
from warp_lattice.engine.checkpoint import read_checkpoint, write_checkpoint

CLI = [sys.executable, "-m", "warp_lattice.cli"]
SMALL = ["run", "cube", "--nodes", "8", "--seed", "1", "--quiet"]


def cli(args, cwd, limit=None, timeout=120, **kwargs):
    """The command line in a subprocess; ``limit``: a file-size limit in bytes (``ulimit -f``)."""
    def preexec():
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          preexec_fn=preexec, **kwargs)


def errors(stderr: str) -> list[str]:
    return [line for line in stderr.strip().splitlines() if line.startswith("warp-lattice: error:")]


def clean(stderr: str) -> bool:
    return "Traceback" not in stderr and "Error in 'pxr" not in stderr


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def usd_samples(path: Path) -> list[tuple]:
    """Every time sample of the lattice in a USD, as (iteration, positions, struts, valences, l0, phase)."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    root, nodes = stage.GetPrimAtPath("/Lattice"), stage.GetPrimAtPath("/Lattice/Nodes")
    struts = stage.GetPrimAtPath("/Lattice/Struts")
    it = root.GetAttribute("warp_lattice:iteration")
    out = []
    for t in it.GetTimeSamples():
        out.append((t, it.Get(t), np.array(nodes.GetAttribute("points").Get(t)),
                    np.array(struts.GetAttribute("warp_lattice:nodeIndices").Get(t) or []),
                    np.array(nodes.GetAttribute("primvars:valence").Get(t)),
                    root.GetAttribute("warp_lattice:l0").Get(t), root.GetAttribute("warp_lattice:phase").Get(t)))
    return out


def same_samples(a, b) -> int:
    """How many samples of ``a`` and ``b`` are identical (time code, iteration, every array, l0, phase)."""
    return sum(x[0] == y[0] and x[1] == y[1] and all(np.array_equal(p, q) for p, q in zip(x[2:5], y[2:5], strict=True))
               and x[5] == y[5] and x[6] == y[6] for x, y in zip(a, b, strict=False))


def layer_data(path: Path) -> dict:
    from pxr import Sdf

    return dict(Sdf.Layer.OpenAsAnonymous(str(path)).customLayerData)


# --- disk full at each output (a real file-size limit: SIGXFSZ ignored, EFBIG reported) --------------------------


def test_disk_full_at_the_usd_keeps_every_sample_as_clips(tmp_path):
    """The single-layer USD passes the limit, its clips do not: exit 4, one line, the report written and saying so,
    the USD on disk holding every sample (composed from its clips)."""
    out = cli([*SMALL, "--every", "5", "--max-iterations", "2000", "--out", "X.usda", "--report", "R.json"],
              tmp_path, limit=200_000)
    assert out.returncode == 4 and clean(out.stderr), out.stderr
    line, = errors(out.stderr)
    assert line.startswith("warp-lattice: error: USD 'X.usda' could not be written at iteration 2,000: File too large")
    assert "'X.usda' holds the save of iteration 2,000, its samples as clips in" in line
    report = json.loads((tmp_path / "R.json").read_text())
    assert report["iterations"] == 2000 and [f["what"] for f in report["outputs"]["failed"]] == ["usd"]
    samples = usd_samples(tmp_path / "X.usda")
    assert [s[1] for s in samples] == [row["iteration"] for row in report["log"]]
    assert layer_data(tmp_path / "X.usda")["warp_lattice:complete"] is False


def test_the_saves_on_the_way_are_quiet_from_another_folder(tmp_path):
    """A run whose USD lies in another folder than the working one saves its samples as clips on the way without a
    word from USD (no clip layer looked for relative to the working folder), and ends as one layer of every sample."""
    (tmp_path / "out").mkdir()
    out = cli([*SMALL, "--every", "5", "--max-iterations", "2000", "--out", "out/X.usdc", "--report", "R.json"],
              tmp_path)
    assert out.returncode == 1 and clean(out.stderr), out.stderr
    assert "Unable to open clip layer" not in out.stderr and "Warning" not in out.stderr, out.stderr
    report = json.loads((tmp_path / "R.json").read_text())
    assert [s[1] for s in usd_samples(tmp_path / "out" / "X.usdc")] == [row["iteration"] for row in report["log"]]


def test_disk_full_everywhere_is_one_line_per_file(tmp_path):
    out = cli([*SMALL, "--every", "5", "--max-iterations", "500", "--out", "X.usda", "--report", "R.json"],
              tmp_path, limit=3000)
    assert out.returncode == 4 and clean(out.stderr), out.stderr
    lines = errors(out.stderr)
    assert len(lines) == 2 and "USD 'X.usda' could not be written" in lines[0] and "File too large" in lines[0]
    assert lines[1] == "warp-lattice: error: report 'R.json' could not be written: File too large"
    assert names(tmp_path) == []  # no partial file, no temporary file, no orphan clips


def test_disk_full_at_the_report(tmp_path):
    out = cli([*SMALL, "--every", "1", "--max-iterations", "2000", "--states-only", "--out", "X.usdc",
               "--report", "R.json"], tmp_path, limit=100_000)
    assert out.returncode == 4 and clean(out.stderr), out.stderr
    assert errors(out.stderr) == ["warp-lattice: error: report 'R.json' could not be written: File too large"]
    assert names(tmp_path) == ["X.usdc"] and layer_data(tmp_path / "X.usdc")["warp_lattice:complete"] is True


def test_disk_full_at_the_checkpoint(tmp_path, monkeypatch, capsys):
    def full(fh, **arrays):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", full)
    code = main([*SMALL, "--every", "100", "--max-iterations", "1000", "--checkpoint-every", "300", "--out",
                 str(tmp_path / "X.usda"), "--report", str(tmp_path / "R.json")])
    err = capsys.readouterr().err
    assert code == 4 and clean(err)
    assert errors(err) == [f"warp-lattice: error: checkpoint {str(tmp_path / 'X.ckpt.npz')!r} could not be written "
                           "at iteration 1,000: No space left on device (no checkpoint of this run is on disk)"]
    assert err.count("warning: checkpoint") == 1
    report = json.loads((tmp_path / "R.json").read_text())
    assert [f["what"] for f in report["outputs"]["failed"]] == ["checkpoint"] and report["iterations"] == 1000
    assert layer_data(tmp_path / "X.usda")["warp_lattice:complete"] is True
    assert names(tmp_path) == ["R.json", "X.usda"]


def test_disk_full_at_the_export(tmp_path, monkeypatch, capsys):
    from warp_lattice.record import export

    def full(path, text):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(export, "atomic_write_text", full)
    code = main([*SMALL, "--max-iterations", "300", "--export", str(tmp_path / "E"), "--report",
                 str(tmp_path / "R.json")])
    err = capsys.readouterr().err
    assert code == 4 and clean(err)
    line, = errors(err)
    assert line.startswith(f"warp-lattice: error: export {str(tmp_path / 'E')!r} could not be written: ")
    assert "No space left on device" in line
    assert json.loads((tmp_path / "R.json").read_text())["outputs"]["failed"][0]["what"] == "export"


# --- read-only targets and folders -----------------------------------------------------------------------------


def test_a_read_only_target_file_is_refused_before_the_run(tmp_path, capsys):
    target = tmp_path / "R.json"
    target.write_text("{}")
    target.chmod(0o444)
    code = main([*SMALL, "--max-iterations", "10", "--report", str(target)])
    assert code == 2 and errors(capsys.readouterr().err) == [
        f"warp-lattice: error: output {str(target)!r} is read-only: make it writable or choose another name"]
    assert target.read_text() == "{}"


def test_a_read_only_folder_is_refused_before_the_run(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        code = main([*SMALL, "--max-iterations", "10", "--out", str(folder / "X.usda")])
    finally:
        folder.chmod(0o755)
    line, = errors(capsys.readouterr().err)
    assert code == 2 and line.endswith(f"cannot be written: its folder {str(folder)!r} is read-only")


def test_a_folder_made_read_only_mid_run(tmp_path, monkeypatch, capsys):
    """At the first state the folder loses its write bits; every later write there fails as it would for a user
    (simulated for root, who could still write). The run ends, every failure is one line, exit 4, and the USD on
    disk is the save before the folder changed."""
    import tempfile

    from warp_lattice import files
    from warp_lattice.record.usd import UsdRecorder

    folder = tmp_path / "out"
    folder.mkdir()
    real_mkstemp, real_state = tempfile.mkstemp, UsdRecorder.state

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and not os.stat(dir).st_mode & stat.S_IWUSR:
            raise PermissionError(13, "Permission denied", os.path.join(dir, "x"))
        return real_mkstemp(*args, dir=dir, **kwargs)

    def state(self, name, snapshot):
        self.save()
        folder.chmod(0o555)
        real_state(self, name, snapshot)

    monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(UsdRecorder, "state", state)
    try:
        code = main([*SMALL, "--every", "500", "--out", str(folder / "X.usda"), "--report", str(folder / "R.json")])
    finally:
        folder.chmod(0o755)
    err = capsys.readouterr().err
    lines = errors(err)
    assert code == 4 and clean(err) and len(lines) == 2, err
    assert "USD" in lines[0] and "Permission denied" in lines[0] and "holds the save of iteration" in lines[0]
    assert lines[1].startswith(f"warp-lattice: error: report {str(folder / 'R.json')!r} could not be written")
    assert layer_data(folder / "X.usda")["warp_lattice:complete"] is False


# --- long names, concurrent writers ----------------------------------------------------------------------------


def test_a_name_too_long_is_refused_before_the_run(tmp_path, capsys):
    code = main([*SMALL, "--max-iterations", "10", "--out", str(tmp_path / ("a" * 300 + ".usda"))])
    line, = errors(capsys.readouterr().err)
    assert code == 2 and "is 305 bytes long; the file system allows 255" in line


def test_a_long_name_gets_a_temporary_name_that_fits(tmp_path, capsys):
    """A 250-character report name: its temporary name (and the checkpoint's, the clips' folder) are cut to fit."""
    stem = "b" * 245
    code = main([*SMALL, "--max-iterations", "600", "--every", "100", "--checkpoint-every", "300",
                 "--out", str(tmp_path / f"{stem}.usda"), "--report", str(tmp_path / f"{stem}.json")])
    assert code == 1 and clean(capsys.readouterr().err)
    assert names(tmp_path) == sorted([f"{stem}.usda", f"{stem}.json", f"{stem}.ckpt.npz"[:255]])


def test_concurrent_runs_writing_the_same_out(tmp_path):
    procs = [subprocess.Popen([*CLI, *SMALL, "--seed", str(seed), "--every", "10", "--max-iterations", "3000",
                               "--out", "X.usda", "--report", f"R{seed}.json"], cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for seed in (1, 2, 3)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    assert all(code == 1 and clean(err) and not errors(err) for code, err in results), results
    assert names(tmp_path) == ["R1.json", "R2.json", "R3.json", "X.usda"]
    ids = {json.loads((tmp_path / f"R{s}.json").read_text())["run_id"] for s in (1, 2, 3)}
    assert layer_data(tmp_path / "X.usda")["warp_lattice:run_id"] in ids and len(ids) == 3


# --- kill -9 at several points, then resume: the USD sample by sample ------------------------------------------

KILL = ["run", "cube", "--nodes", "27", "--seed", "2", "--every", "100", "--checkpoint-every", "1000",
        "--max-iterations", "9000", "--quiet", "--out", "X.usda", "--report", "R.json"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("whole")
    assert cli(KILL, folder).returncode == 1
    return usd_samples(folder / "X.usda")


@pytest.mark.parametrize("checkpoints", [1, 3, 6])
def test_kill_9_then_resume_holds_every_sample(tmp_path, uninterrupted, checkpoints, capsys):
    proc = subprocess.Popen([*CLI, *KILL], cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt, seen, end = tmp_path / "X.ckpt.npz", 0, time.monotonic() + 120
    last = None
    while proc.poll() is None and time.monotonic() < end:  # kill right after the k-th checkpoint is renamed in
        stamp = ckpt.stat().st_mtime_ns if ckpt.exists() else None
        if stamp is not None and stamp != last:
            seen, last = seen + 1, stamp
            if seen == checkpoints:
                proc.kill()
                break
        time.sleep(0.002)
    proc.wait()
    if proc.returncode != -signal.SIGKILL:
        pytest.skip("the run ended before the kill")
    saved = read_checkpoint(ckpt).iteration
    assert saved >= 1000 * checkpoints
    on_disk = usd_samples(tmp_path / "X.usda")  # the killed run's file: valid, not behind its checkpoint
    assert on_disk[-1][1] >= saved and layer_data(tmp_path / "X.usda")["warp_lattice:complete"] is False
    code = main([*KILL[:-4], "--out", str(tmp_path / "X.usda"), "--report", str(tmp_path / "R.json"), "--resume",
                 str(ckpt)])
    assert code == 1 and clean(capsys.readouterr().err)
    resumed = usd_samples(tmp_path / "X.usda")
    assert len(resumed) == len(uninterrupted) == 90
    assert same_samples(resumed, uninterrupted) == len(uninterrupted)
    meta = layer_data(tmp_path / "X.usda")
    assert list(meta["warp_lattice:resumed_from"]) == [saved] and meta["warp_lattice:complete"] is True
    report = json.loads((tmp_path / "R.json").read_text())
    assert report["resumed_from"] == saved and report["usd"]["resumed_from"] == [saved]
    assert not [n for n in names(tmp_path) if n.endswith(".clips")]


def test_resume_refuses_an_out_another_run_wrote_since(tmp_path, capsys):
    """Run A interrupted, run B with the same --out, A resumed as its message says: refused, B's file untouched."""
    a = [*SMALL, "--every", "100", "--max-iterations", "600", "--checkpoint", str(tmp_path / "A.ckpt.npz"),
         "--out", str(tmp_path / "X.usda")]
    assert main(a) == 1
    assert main([*SMALL, "--seed", "5", "--max-iterations", "300", "--out", str(tmp_path / "X.usda")]) == 1
    before = (tmp_path / "X.usda").read_bytes()
    capsys.readouterr()
    code = main([*a, "--resume", str(tmp_path / "A.ckpt.npz")])
    line, = errors(capsys.readouterr().err)
    assert code == 2 and line.startswith(f"warp-lattice: error: USD {str(tmp_path / 'X.usda')!r} was written by "
                                         "another run")
    assert (tmp_path / "X.usda").read_bytes() == before


def test_default_checkpoint_names_never_collide(tmp_path, capsys):
    for n in ("200", "40"):
        main(["run", "cube", "--nodes", "8", "--quiet", "--max-iterations", "50", "--checkpoint-every", "50",
              "--out", str(tmp_path / f"cube.n{n}.usda")])
    assert {"cube.n200.ckpt.npz", "cube.n40.ckpt.npz"} <= set(names(tmp_path))


# --- corrupted and mismatched checkpoints -----------------------------------------------------------------------


@pytest.fixture()
def checkpoint(tmp_path):
    path = tmp_path / "C.ckpt.npz"
    assert main([*SMALL, "--max-iterations", "400", "--checkpoint", str(path)]) == 1
    return path


def _alter(path, how):
    c = read_checkpoint(path)
    how(c)
    write_checkpoint(path, c)


def _meta(path, how):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays["meta"].tobytes())
    how(meta)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


CORRUPTIONS = {
    "positions of 9 nodes": (lambda p: _alter(p, lambda c: c.state_arrays.update(x=np.zeros((9, 3), np.float32))),
                             "holds positions of shape (9, 3) for 8 nodes"),
    "velocities of 5 nodes": (lambda p: _alter(p, lambda c: c.state_arrays.update(v=np.zeros((5, 3), np.float32))),
                              "array 'v' has shape (5, 3), a run of 8 nodes needs (8, 3)"),
    "slot order out of range": (lambda p: _alter(p, lambda c: c.state_arrays["ids"].__setitem__(0, 10**6)),
                                "'ids' is not a permutation of the 8 nodes"),
    "candidate out of range": (lambda p: _alter(p, lambda c: c.state_arrays["candidates"].__setitem__(
        (0, 0), 10**6)), "holds node indices outside 0..7"),
    "NaN positions": (lambda p: _alter(p, lambda c: c.state_arrays["x"].__setitem__((0, 0), np.nan)),
                      "array 'x' holds non-finite values"),
    "an array missing": (lambda p: _alter(p, lambda c: c.state_arrays.pop("clearance")), "lacks the array"),
    "meta missing a key": (lambda p: _meta(p, lambda m: m.pop("mean_valence")), "lacks 'mean_valence'"),
    "an unknown phase": (lambda p: _meta(p, lambda m: m["controller"].update(phase="sideways")),
                         "holds an unknown phase 'sideways'"),
    "a non-numeric iteration": (lambda p: _meta(p, lambda m: m.update(iteration="many")),
                                "iteration = 'many' is not a count"),
    "a controller field of another type": (lambda p: _meta(p, lambda m: m["controller"].update(l0="far")),
                                           "controller state is not this version's"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:200]), "cannot be read"),
    "not an archive": (lambda p: p.write_text("hello"), "not an .npz archive"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_a_corrupted_or_mismatched_checkpoint_is_one_line(checkpoint, case, capsys):
    damage, words = CORRUPTIONS[case]
    damage(checkpoint)
    capsys.readouterr()
    code = main([*SMALL, "--max-iterations", "800", "--resume", str(checkpoint)])
    err = capsys.readouterr().err
    line, = errors(err)
    assert code == 2 and clean(err) and words in line, line


# --- inputs that are not regular files --------------------------------------------------------------------------


@pytest.mark.parametrize("what", ["scene", "mesh", "lattice", "checkpoint"])
def test_a_fifo_is_refused_not_read(tmp_path, what):
    fifo = tmp_path / {"scene": "s.toml", "mesh": "m.obj", "lattice": "l.json", "checkpoint": "c.npz"}[what]
    os.mkfifo(fifo)
    args = {"scene": ["run", str(fifo)], "lattice": ["analyze", str(fifo)],
            "checkpoint": [*SMALL, "--resume", str(fifo)]}.get(what)
    if what == "mesh":
        (tmp_path / "s.toml").write_text('[envelope]\nmesh = "m.obj"\n')
        args = ["run", str(tmp_path / "s.toml")]
    out = cli(args, tmp_path, timeout=60)
    line, = errors(out.stderr)
    assert out.returncode == 2 and clean(out.stderr) and f"{str(fifo)!r} is a FIFO, not a regular file" in line


@pytest.mark.parametrize("content,words", [
    ({"positions": [[1e300, 0, 0], [0, 1e300, 0]], "edges": [[0, 1]]}, "beyond the 1e+150"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
], ids=["1e300", "deep"])
def test_analyze_of_extreme_json_is_one_line(tmp_path, capsys, content, words):
    path = tmp_path / "l.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    code = main(["analyze", str(path)])
    line, = errors(capsys.readouterr().err)
    assert code == 2 and words in line


def test_an_experiment_range_is_checked_before_it_is_expanded(capsys):
    from warp_lattice.errors import ParamError
    from warp_lattice.experiment.counts import parse_counts, parse_seeds

    with pytest.raises(ParamError, match="between 4 and"):
        parse_counts("4:1000000000")
    with pytest.raises(ParamError, match="at most"):
        parse_seeds("1:1000000000")


# --- signals in every phase ------------------------------------------------------------------------------------


@pytest.mark.parametrize("delay", [0.2, 0.6, 1.2])
@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_during_start_up(tmp_path, delay, signum, code):
    """While the command imports its libraries and checks its inputs: the promised line and status, never a
    traceback, never ignored."""
    # a run long enough (2.5 s on the 2-core VM) that every delay falls before its end, on a fast machine too (8 nodes
    # ended in 1.4 s, and a signal at 1.2 s came in its last milliseconds: see the teardown test below)
    proc = subprocess.Popen([*CLI, "run", "cube", "--nodes", "100", "--seed", "1", "--quiet", "--out", "X.usda"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    name = signal.Signals(signum).name
    assert proc.returncode == code and clean(err), err
    assert f"warp-lattice: interrupted by {name}" in err.strip().splitlines()[-1]


def test_sighup_during_the_run_is_sigterm(tmp_path):
    proc = subprocess.Popen([*CLI, "run", "cube", "--nodes", "27", "--quiet", "--every", "100", "--checkpoint-every",
                             "500", "--out", "X.usda", "--report", "R.json"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 120
    while not (tmp_path / "X.ckpt.npz").exists() and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.02)
    proc.send_signal(signal.SIGHUP)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 129 and clean(err), err
    assert "warp-lattice: interrupted by SIGHUP at iteration" in err and "state saved to X.ckpt.npz" in err
    report = json.loads((tmp_path / "R.json").read_text())
    assert report["interrupted"] and report["reliability"]["interrupted_by"] == "SIGHUP"
    assert read_checkpoint(tmp_path / "X.ckpt.npz").reason == "interrupt"


def test_a_signal_in_the_last_iteration_leaves_a_converged_run_converged(tmp_path, capsys, monkeypatch):
    from warp_lattice.record.usd import UsdRecorder

    real = UsdRecorder.state

    def state(self, name, snapshot):  # the after_compression state is saved in the last iteration
        if name == "after_compression":
            os.kill(os.getpid(), signal.SIGINT)
        real(self, name, snapshot)

    monkeypatch.setattr(UsdRecorder, "state", state)
    code = main([*SMALL, "--out", str(tmp_path / "X.usda"), "--report", str(tmp_path / "R.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and err == ["warp-lattice: interrupted by SIGINT while the run's files were written (they are "
                                   "whole; nothing after the run was done)"]
    report = json.loads((tmp_path / "R.json").read_text())
    assert report["converged"] is True and report["interrupted"] is False


def test_a_signal_during_analyze(tmp_path):
    # a chain of 1,200 nodes: its rank check (dense: 3,597 mechanisms) keeps the analysis busy for a second or two
    (tmp_path / "l.json").write_text(json.dumps({"positions": np.random.default_rng(1).random((1200, 3)).tolist(),
                                                 "edges": [[i, i + 1] for i in range(1199)]}))
    for delay in (1.5, 3.0, 6.0):
        proc = subprocess.Popen([*CLI, "analyze", "l.json"], cwd=tmp_path, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
        if proc.returncode != -signal.SIGTERM:
            break
        # killed by the platform's default action: on a loaded machine the interpreter had not yet reached the
        # package (which defers signals from its first import; test_a_signal_during_start_up covers that), so the
        # signal came before any command of ours: try again later in the start-up
    if proc.returncode == 0:
        pytest.skip("the analysis ended before the signal")
    assert proc.returncode == 143 and clean(err), (proc.returncode, err)
    assert err.strip().splitlines()[-1] == "warp-lattice: interrupted by SIGTERM"


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_while_the_process_tears_down(signum, code):
    """After the command has answered, while the process exits (atexit handlers, the libraries' finalisers): the
    signal's line and status at once, never the default action's silent kill."""
    script = ("import atexit, sys, time; atexit.register(time.sleep, 30); sys.argv = ['warp-lattice', 'scenes']; "
              "from warp_lattice.cli import entry; entry()")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    out = proc.stdout.readline()  # the command is under way; its table ends before the teardown's sleep
    time.sleep(2.0)
    proc.send_signal(signum)
    rest, err = proc.communicate(timeout=60)
    name = signal.Signals(signum).name
    assert out and proc.returncode == code, (proc.returncode, err)
    assert err.strip().splitlines()[-1] == f"warp-lattice: interrupted by {name}" and clean(err), err
