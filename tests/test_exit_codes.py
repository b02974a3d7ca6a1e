"""Exit status of `warp-lattice run`: 0 converged, 1 not converged, 2 bad input, 3 runtime failure, 4 an output could
not be written, 130/143/129 interrupted (the last ones in tests/test_reliability_interrupt.py,
tests/test_interrupt_closing.py and tests/test_faults.py)."""

import importlib
import subprocess
import sys

import pytest

from warp_lattice.cli import (
    EXIT_BAD_INPUT,
    EXIT_CONVERGED,
    EXIT_NOT_CONVERGED,
    EXIT_OUTPUT_FAILED,
    EXIT_RUN_FAILED,
    main,
)
from warp_lattice.errors import CapacityError
from warp_lattice.record.usd import LatticeStage

simulate_module = importlib.import_module("warp_lattice.engine.loop")  # (where the loop takes its samples)


def _fail_at_sample(monkeypatch, exc, after=1):
    """The run's ``after``-th sample raises ``exc`` (a fault in the middle of the run)."""
    real, calls = simulate_module._sample, []

    def failing(result, recorders, snap):
        calls.append(snap.iteration)
        if len(calls) > after:
            raise exc
        return real(result, recorders, snap)

    monkeypatch.setattr(simulate_module, "_sample", failing)


def test_the_codes_are_the_documented_ones():
    assert (EXIT_CONVERGED, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_OUTPUT_FAILED) == (0, 1, 2, 3, 4)
    from warp_lattice import cli

    assert "3 runtime failure" in cli.EPILOG and "2 bad input" in cli.EPILOG and "4 an output" in cli.EPILOG
    for line in ("- 0: the run converged", "- 1: it did not converge", "- 2: bad input", "- 3: a runtime failure",
                 "- 4: the run ended, but an output could not be written", "- 130 / 143 / 129"):
        assert line in cli.__doc__


def test_not_converged_is_1_and_bad_input_is_2(capsys):
    assert main(["run", "cube", "--nodes", "8", "--max-iterations", "20", "--quiet"]) == EXIT_NOT_CONVERGED
    assert main(["run", "cube", "--nodes", "2", "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("warp-lattice: error: simulation.nodes = 2 cannot meet")


def test_the_removed_scatter_pass_is_bad_input_before_the_run(tmp_path, capsys):
    scene = tmp_path / "scatter.toml"
    scene.write_text('[simulation]\nforce_pass = "scatter"\n')
    code = main(["run", str(scene), "--nodes", "8", "--quiet", "--out", str(tmp_path / "y.usda")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT and len(err) == 1
    assert "simulation.force_pass = 'scatter' must be gather" in err[0] and "no longer offered" in err[0]
    assert not (tmp_path / "y.usda").exists()


def test_a_buffer_that_cannot_grow_mid_run_is_3(monkeypatch, capsys):
    _fail_at_sample(monkeypatch, CapacityError("spring buffer cannot grow to 123 springs on cpu: out of memory"))
    code = main(["run", "cube", "--nodes", "8", "--every", "10", "--max-iterations", "100", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_RUN_FAILED and len(err) == 1
    assert err[0] == "warp-lattice: error: run failed: spring buffer cannot grow to 123 springs on cpu: out of memory"


def test_a_write_failure_mid_run_is_4_and_the_run_goes_on(monkeypatch, tmp_path, capsys):
    """Every save of the USD fails (a full disk): the run ends all the same, the report says which file failed, and
    the last line names the file and the system's words; status 4."""
    import json

    from warp_lattice.record import usd

    out, report = tmp_path / "x.usda", tmp_path / "r.json"

    def full_disk(layer, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(usd, "export_layer", full_disk)
    code = main(["run", "cube", "--nodes", "8", "--every", "10", "--max-iterations", "300", "--quiet", "--out",
                 str(out), "--report", str(report)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_OUTPUT_FAILED, err
    assert err[-1].startswith(f"warp-lattice: error: USD {str(out)!r} could not be written at iteration ")
    assert "No space left on device" in err[-1] and err[-1].endswith("(no save of this run is on disk)")
    assert sum("warning: USD" in line for line in err) == 1  # warned once, at the first failure
    data = json.loads(report.read_text())
    assert data["iterations"] == 300 and [f["what"] for f in data["outputs"]["failed"]] == ["usd"]
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_a_usd_library_refusal_is_an_output_error(monkeypatch, tmp_path):
    """pxr's own errors on export become one line naming the file."""
    from pxr import Sdf

    from warp_lattice.errors import OutputError

    stage = LatticeStage(tmp_path / "x.usdc", 0.001, 1.0)
    monkeypatch.setattr(Sdf.Layer, "Export", lambda self, path: False)
    with pytest.raises(OutputError, match="x.usdc' cannot be written"):
        stage.save()
    assert not list(tmp_path.iterdir())


def test_an_internal_error_is_3_with_its_traceback(monkeypatch, capsys):
    _fail_at_sample(monkeypatch, ValueError("boom"))
    code = main(["run", "cube", "--nodes", "8", "--every", "10", "--max-iterations", "100", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_RUN_FAILED and "Traceback" in err and "ValueError: boom" in err
    assert err.strip().splitlines()[-1].startswith("warp-lattice: error: internal error (ValueError: boom)")


def test_exit_status_of_the_process(tmp_path):
    """The status as a shell sees it (the console script's path: ``sys.exit(main())``)."""
    out = subprocess.run([sys.executable, "-m", "warp_lattice.cli", "run", "cube", "--nodes", "1"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == EXIT_BAD_INPUT and "Traceback" not in out.stderr


@pytest.mark.parametrize("command", [["scenes"], ["reference", "scp", "--per-side", "3"]], ids=["scenes", "reference"])
def test_a_closed_stdout_is_no_traceback(command):
    """`warp-lattice ... | head`: the reader is gone before the table is printed; the command ends quietly with its
    own status (0 here), no BrokenPipeError traceback and no "Exception ignored" at exit."""
    import os

    read, write = os.pipe()
    os.close(read)  # the reader is gone: every write to the pipe fails with EPIPE
    try:
        out = subprocess.run([sys.executable, "-m", "warp_lattice.cli", *command], stdout=write, stderr=subprocess.PIPE,
                             text=True, timeout=300)
    finally:
        os.close(write)
    assert out.returncode == 0, out.stderr
    for noise in ("Traceback", "BrokenPipeError", "Exception ignored"):
        assert noise not in out.stderr
