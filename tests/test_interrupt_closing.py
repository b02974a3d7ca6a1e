"""Signals while a run writes its closing files, and after the run: files stay whole, the user gets one line.

In-process and exact: a recorder or a patched step sends the signal to this process at the moment under test.
"""

import json
import os
import signal

import pytest

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.engine.interrupts import Interrupted, StopOnSignals, raise_on_signals
from warp_lattice.engine.simulate import Recorder
from warp_lattice.record.report import ReportRecorder


def small_scene(iterations=300):
    return load_scene("cube").replace(simulation={"nodes": 30, "seed": 1, "max_iterations": iterations})


class SignalsInEnd(Recorder):
    """Sends SIGINT then SIGTERM to this process from its ``end``, as an impatient user pressing again."""

    def __init__(self):
        self.after = None

    def end(self, result):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        self.after = "reached"  # the signals did not raise


def test_signals_while_closing_wait_for_the_files(tmp_path):
    """Without the hold, the first signal in ``end`` raises KeyboardInterrupt and the report is never written."""
    early, report = SignalsInEnd(), tmp_path / "R.json"
    result = simulate(small_scene(), "cpu", [early, ReportRecorder(report)])
    assert early.after == "reached" and result.iterations == 300
    assert result.late_signal == "SIGINT" and not result.interrupted  # noted: the run itself had ended
    data = json.loads(report.read_text())
    assert data["iterations"] == 300 and data["interrupted"] is False


def test_a_signal_while_the_files_are_written_ends_the_command_there(tmp_path, capsys, monkeypatch):
    """The CLI finishes the files, then skips the analysis and exits as interrupted, with one line."""
    pytest.importorskip("scipy")
    from warp_lattice.analysis import summary

    original = ReportRecorder.end

    def end_with_a_signal(self, result):
        os.kill(os.getpid(), signal.SIGTERM)
        original(self, result)

    def no_analysis(*args, **kwargs):
        raise AssertionError("the analysis ran after the signal")

    monkeypatch.setattr(ReportRecorder, "end", end_with_a_signal)
    monkeypatch.setattr(summary, "analyze_lattice", no_analysis)
    report = tmp_path / "R.json"
    got = main(["run", "cube", "--nodes", "30", "--max-iterations", "300", "--analyze", "--report", str(report),
                "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert got == 143 and err == ["warp-lattice: interrupted by SIGTERM while the run's files were written (they "
                                  "are whole; nothing after the run was done)"]
    assert json.loads(report.read_text())["iterations"] == 300


def test_stop_on_signals_holds_and_notes(tmp_path):
    before = signal.getsignal(signal.SIGINT)  # (SIG_IGN where the suite was started in the background)
    with StopOnSignals() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.signal_name == "SIGINT"
        with pytest.raises(KeyboardInterrupt):  # a second signal in the loop stops at once
            os.kill(os.getpid(), signal.SIGTERM)
        stop.hold()
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.held == ["SIGTERM", "SIGINT"] and stop.signal_name == "SIGINT"
    assert signal.getsignal(signal.SIGINT) is before  # the previous handlers are back


def test_raise_on_signals_names_the_signal():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as caught, raise_on_signals():
        os.kill(os.getpid(), signal.SIGTERM)
    assert caught.value.signal_name == "SIGTERM" and isinstance(caught.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) is before


def test_usd_save_cut_short_keeps_the_last_file_and_drops_the_partial(tmp_path, monkeypatch):
    pytest.importorskip("pxr")
    from pxr import Usd

    from warp_lattice.record import usd

    out = tmp_path / "X.usda"
    recorder = usd.UsdRecorder(out)
    simulate(small_scene(100), "cpu", [recorder])
    good = out.read_bytes()

    def cut(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(usd.os, "replace", cut)
    with pytest.raises(KeyboardInterrupt):
        recorder.save()
    assert out.read_bytes() == good and Usd.Stage.Open(str(out))
    assert [p.name for p in tmp_path.iterdir()] == ["X.usda"]  # no .X.tmp.usda left behind


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_in_the_analysis_after_the_run_is_one_line(tmp_path, capsys, monkeypatch, signum, code):
    """SIGTERM's default would end the process silently, mid-analysis; now: a line, and the run's report."""
    pytest.importorskip("scipy")
    from warp_lattice.analysis import summary

    def interrupted_analysis(*args, **kwargs):
        os.kill(os.getpid(), signum)
        raise AssertionError("the signal should have stopped the analysis")  # pragma: no cover

    monkeypatch.setattr(summary, "analyze_lattice", interrupted_analysis)
    report = tmp_path / "R.json"
    got = main(["run", "cube", "--nodes", "30", "--seed", "1", "--max-iterations", "20000", "--analyze",
                "--report", str(report), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    name = signal.Signals(signum).name
    assert got == code and err == [f"warp-lattice: interrupted by {name} after the run, in the analysis; "
                                   f"{report} holds the run without its analysis"]
    data = json.loads(report.read_text())
    assert data["iterations"] > 0 and data["states"]
    assert not any("analysis" in state for state in data["states"].values())


def test_an_interrupted_run_skips_the_analysis_and_the_figures(tmp_path, capsys, monkeypatch):
    """Ctrl-C means stop: the files and the report are written, the slow extras are not, and the line says so."""
    pytest.importorskip("scipy")
    from warp_lattice.analysis import summary

    sent = []

    def sample_then_signal(self, snapshot):
        if not sent and snapshot.iteration >= 1000:
            sent.append(snapshot.iteration)
            os.kill(os.getpid(), signal.SIGINT)

    def no_analysis(*args, **kwargs):
        raise AssertionError("the analysis ran after the interrupt")

    monkeypatch.setattr(ReportRecorder, "sample", sample_then_signal, raising=False)
    monkeypatch.setattr(summary, "analyze_lattice", no_analysis)
    report, figures = tmp_path / "R.json", tmp_path / "figs"
    got = main(["run", "cube", "--nodes", "30", "--every", "100", "--analyze", "--figures", str(figures),
                "--report", str(report), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert got == 130 and len(err) == 1 and sent, err
    assert err[0].startswith("warp-lattice: interrupted by SIGINT at iteration ")
    assert err[0].endswith("; --analyze and --figures skipped (`warp-lattice analyze` runs them on the files)")
    data = json.loads(report.read_text())
    assert data["interrupted"] is True and data["reliability"]["interrupted_by"] == "SIGINT"
    assert not any(figures.glob("*.png"))
