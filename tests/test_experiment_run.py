"""A reduced experiment end to end on an in-process Dask cluster (CPU): outputs, resume, failures, the CLI.

Runs are tiny (4-8 nodes, one compression: about 2 s each on two cores); the cluster's worker
is a thread of the test process, so Warp's kernels are loaded once.
"""

import csv
import functools
import json
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from warp_lattice.cli import main  # noqa: E402
from warp_lattice.errors import OutputError  # noqa: E402
from warp_lattice.experiment.batch import simulate_each  # noqa: E402
from warp_lattice.experiment.cluster import start_local_cluster  # noqa: E402
from warp_lattice.experiment.figures import FIGURES  # noqa: E402
from warp_lattice.experiment.runner import run_experiment  # noqa: E402
from warp_lattice.experiment.statements import STATEMENTS  # noqa: E402
from warp_lattice.experiment.tasks import ExperimentConfig  # noqa: E402

SHORT = {"compression": {"count": 1}}


@pytest.fixture(scope="module")
def cluster():
    c = start_local_cluster(["cpu"], processes=False)
    yield c
    c.close()


@pytest.fixture(scope="module")
def client(cluster):
    cl = distributed.Client(cluster)
    yield cl
    cl.close()


def logged_batch(tasks, device, log: str, fail_nodes: int | None = None):
    """A batch function that notes each task it runs (one line per task) and can fail on purpose."""
    with open(log, "a") as fh:
        for t in tasks:
            fh.write(f"{t.nodes} {t.seed}\n")
    if any(t.nodes == fail_nodes for t in tasks):
        raise RuntimeError(f"a worker lost at {fail_nodes} nodes")
    return simulate_each(tasks, device)


def _ran(log: Path) -> list[str]:
    return log.read_text().split("\n")[:-1] if log.exists() else []


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def reduced(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("exp") / "results"
    log = out.parent / "ran.txt"
    cfg = ExperimentConfig(counts=(4, 5, 8), seeds=(1,), overrides=SHORT)
    run = run_experiment(cfg, out, client=client, batch_fn=functools.partial(logged_batch, log=str(log)),
                         progress=None)
    return cfg, out, log, run


def test_reduced_experiment_writes_every_output(reduced):
    _, out, log, run = reduced
    assert (run.total, run.ran, run.skipped, run.failed) == (3, 3, 0, [])
    assert sorted(_ran(log)) == ["4 1", "5 1", "8 1"]
    files = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert files == ["n0004_s001.json", "n0005_s001.json", "n0008_s001.json"]
    rec = json.loads((out / "runs" / "n0008_s001.json").read_text())
    assert rec["complete"] is True and rec["task"] == {"scene": "cube", "nodes": 8, "seed": 1}
    assert rec["log"] and rec["log"][0]["iteration"] == 500 and "mean_abs_deviation" in rec["log"][0]
    assert rec["bracing"]["mechanisms_before"] == 6 and rec["bracing"]["added"] == 6 and rec["bracing"]["rigid"]
    for state in ("before_compression", "after_compression"):
        st = rec["states"][state]
        assert len(st["lattice"]["positions"]) == 8 and st["lattice"]["edges"]
        a = st["analysis"]
        for section in ("geometry", "topology", "rigidity", "considerations", "structure_dynamic", "truss"):
            assert section in a and "skipped" not in a[section], section

    runs = _csv(out / "runs.csv")
    assert len(runs) == 6 and {r["state"] for r in runs} == {"before_compression", "after_compression"}
    eight = next(r for r in runs if r["nodes"] == "8" and r["state"] == "after_compression")
    assert int(eight["springs"]) == len(rec["states"]["after_compression"]["lattice"]["edges"])
    for col in ("mean_length", "mean_abs_deviation_pct", "average_valence", "valence_3", "strain_pct",
                "displacement", "centroid_displacement", "rigidity_rank", "truss_mechanism"):
        assert eight[col] != "", col
    means = _csv(out / "means.csv")
    assert len(means) == 6 and all(m["runs"] == "1" for m in means)
    assert len(json.loads((out / "runs.json").read_text())) == 6
    assert _csv(out / "logs.csv")[0]["nodes"] in ("4", "5", "8")
    refs = _csv(out / "references.csv")
    assert {r["kind"] for r in refs} == {"fcc", "hcp", "scp"}
    assert any(r["kind"] == "scp" and r["nodes"] == "8" and r["springs"] == "12" for r in refs)
    assert json.loads((out / "pca.json").read_text())["after_compression"]["counts"] == [4, 5, 8]
    assert len(_csv(out / "correlation.csv")) == 9

    for name in FIGURES:
        png = out / "figures" / name
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    report = (out / "report.md").read_text()
    assert "| # | Fig. | The thesis says | This reproduction | Verdict | Criterion |" in report
    assert report.count("](figures/fig") == len(FIGURES)
    assert "- Pace: the thesis's (`controller.pace = \"thesis\"`: l0 step 0.0001 L" in report
    braced = [line for line in report.splitlines() if line.startswith("- Rigidity of the final lattices (3 checked)")]
    assert len(braced) == 1 and "6 in all" in braced[0] and "3 of 3 rigid after" in braced[0], braced
    verdicts = json.loads((out / "statements.json").read_text())
    assert len(verdicts) == len(STATEMENTS)
    assert {v["verdict"] for v in verdicts} <= {"agrees", "differs", "not testable"}
    assert "agrees" in {v["verdict"] for v in verdicts}
    laman = next(v for v in verdicts if v["key"] == "laman")
    assert laman["measured"] in report and laman["verdict"] in report


def test_resume_runs_only_what_is_missing(reduced, client):
    cfg, out, log, _ = reduced
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    more = ExperimentConfig(counts=(4, 5, 6, 8), seeds=(1,), overrides=SHORT)
    with pytest.raises(OutputError, match="--resume"):
        run_experiment(more, out, client=client, progress=None, outputs=False)
    run = run_experiment(more, out, client=client, resume=True, outputs=False, progress=None,
                         batch_fn=functools.partial(logged_batch, log=str(log)))
    assert (run.ran, run.skipped) == (1, 3)
    assert _ran(log)[3:] == ["6 1"]  # nothing finished was redone
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json") if p.name in before} == before


def test_a_failed_batch_is_reported_and_resumed(client, tmp_path):
    out, log = tmp_path / "results", tmp_path / "ran.txt"
    cfg = ExperimentConfig(counts=(4, 5), seeds=(1,), overrides=SHORT)
    failing = functools.partial(logged_batch, log=str(log), fail_nodes=5)
    run = run_experiment(cfg, out, client=client, batch_fn=failing, outputs=False, progress=None)
    assert run.ran == 1 and len(run.failed) == 1 and "n0005_s001" in run.failed[0]
    assert [p.name for p in (out / "runs").glob("*.json")] == ["n0004_s001.json"]
    run = run_experiment(cfg, out, client=client, resume=True, outputs=False, progress=None,
                         batch_fn=functools.partial(logged_batch, log=str(log)))
    assert (run.ran, run.skipped, run.failed) == (1, 1, [])
    assert _ran(log) == ["5 1", "4 1", "5 1"]


def test_cli_experiment_on_a_scheduler(cluster, tmp_path, capsys):
    out = tmp_path / "results"
    argv = ["experiment", "--out", str(out), "--counts", "4", "--seeds", "1", "--compressions", "1",
            "--scheduler", cluster.scheduler_address]
    assert main(argv) == 0
    assert (out / "runs" / "n0004_s001.json").is_file() and (out / "report.md").is_file()
    assert main(argv) == 2  # finished runs exist: refuse without --resume
    assert "--resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
    assert "1 already there" in capsys.readouterr().out
    assert main(["experiment", "--out", str(out), "--report-only"]) == 0
    assert main(["experiment", "--out", str(tmp_path / "x"), "--counts", "2"]) == 2


@pytest.mark.parametrize("scheduler,expect", [("foo://bar", "unknown address scheme 'foo'"),
                                              ("tcp://127.0.0.1:1", "Timed out trying to connect")],
                         ids=["bad-scheme", "unreachable"])
def test_a_scheduler_that_cannot_be_reached_is_one_line(tmp_path, capsys, monkeypatch, scheduler, expect):
    from warp_lattice.experiment import cluster as cluster_module

    monkeypatch.setattr(cluster_module, "SCHEDULER_TIMEOUT_S", 1)
    code = main(["experiment", "--out", str(tmp_path / "ex"), "--seeds", "1", "--counts", "4",
                 "--scheduler", scheduler])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"warp-lattice: error: cannot connect to the scheduler '{scheduler}': ") and expect in err


def test_cli_experiment_sets_a_parameter_of_every_run(tmp_path, capsys):
    """--set: one switch of an ablation, applied to every run and stated in the report; a bad one is one line."""
    out = tmp_path / "results"
    argv = ["experiment", "--out", str(out), "--counts", "4", "--seeds", "1", "--compressions", "1",
            "--no-truss", "--no-rigidity", "--set", "simulation.damping=0.99", "--set", "controller.refill=false"]
    assert main(argv) == 0
    run = json.loads((out / "runs" / "n0004_s001.json").read_text())
    assert run["parameters"]["simulation"]["damping"] == 0.99 and run["parameters"]["controller"]["refill"] is False
    report = (out / "report.md").read_text()
    assert "simulation" in report and "'damping': 0.99" in report and "'refill': False" in report
    capsys.readouterr()
    assert main(["experiment", "--out", str(tmp_path / "bad"), "--counts", "4", "--set", "simulation.dampng=0.9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "dampng" in err[0] and "damping" in err[0]
    assert main(["experiment", "--out", str(tmp_path / "bad2"), "--counts", "4", "--set", "damping"]) == 2
    assert "SECTION.KEY=VALUE" in capsys.readouterr().err
