"""The experiment's pieces without simulating: counts, batches, the store, tables, statements, devices."""

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from warp_lattice.errors import OutputError, ParamError
from warp_lattice.experiment.aggregate import mean_rows, write_table
from warp_lattice.experiment.batch import load_batch_fn, make_batches, simulate_each, simulate_worlds
from warp_lattice.experiment.cluster import close_local, local_devices, open_client, worker_device
from warp_lattice.experiment.counts import NAMED_COUNTS, THESIS_COUNTS, parse_counts, parse_seeds
from warp_lattice.experiment.dataset import Dataset
from warp_lattice.experiment.statements import check_statements
from warp_lattice.experiment.store import ResultsStore
from warp_lattice.experiment.tasks import SCHEMA, ExperimentConfig, Task


def test_thesis_counts_are_82_from_4_to_240_with_the_named_ones():
    assert len(THESIS_COUNTS) == 82
    assert THESIS_COUNTS[0] == 4 and THESIS_COUNTS[-1] == 240
    assert list(THESIS_COUNTS[:26]) == list(range(4, 30))  # every count below 30
    assert set(NAMED_COUNTS) <= set(THESIS_COUNTS)
    assert {8, 27, 64, 125, 216} <= set(THESIS_COUNTS)  # the SCP cubes
    steps = np.diff(THESIS_COUNTS)
    assert steps.min() >= 1 and list(THESIS_COUNTS) == sorted(set(THESIS_COUNTS))


def test_parse_counts_and_seeds():
    assert parse_counts("thesis") == list(THESIS_COUNTS)
    assert parse_counts("4:8,10, 6") == [4, 5, 6, 7, 10]
    assert parse_seeds("5") == [1, 2, 3, 4, 5]
    assert parse_seeds("1,3,7") == [1, 3, 7] and parse_seeds("2:4") == [2, 3]
    for bad in ("", "3", "x", "8:4", "4:30,abc"):
        with pytest.raises(ParamError):
            parse_counts(bad)
    for bad in ("0", "-1", "a"):
        with pytest.raises(ParamError):
            parse_seeds(bad)


def test_batches_group_one_node_count_largest_first():
    tasks = ExperimentConfig(counts=(4, 8, 20), seeds=(1, 2, 3)).tasks()
    batches = make_batches(tasks, 2)
    assert [[(t.nodes, t.seed) for t in b] for b in batches] == [
        [(20, 1), (20, 2)], [(20, 3)], [(8, 1), (8, 2)], [(8, 3)], [(4, 1), (4, 2)], [(4, 3)]]
    assert all(len(b) == 1 for b in make_batches(tasks, 1))
    with pytest.raises(ParamError):
        make_batches(tasks, 0)


def test_mixed_batches_share_the_nodes_evenly():
    tasks = ExperimentConfig(counts=(4, 8, 20), seeds=(1, 2)).tasks()
    batches = make_batches(tasks, 3, mix_counts=True)
    assert [[(t.nodes, t.seed) for t in b] for b in batches] == [
        [(20, 1), (8, 1), (4, 1)], [(20, 2), (8, 2), (4, 2)]]
    assert [len(b) for b in make_batches(tasks, 4, mix_counts=True)] == [3, 3]


def test_batch_fn_is_pluggable_by_name():
    assert load_batch_fn(None) is simulate_worlds
    assert load_batch_fn("worlds") is simulate_worlds and load_batch_fn("each") is simulate_each
    assert load_batch_fn("warp_lattice.experiment.batch:simulate_each") is simulate_each
    for bad in ("nomodule", "warp_lattice.experiment.batch:nothing", "no.such.module:f"):
        with pytest.raises(ParamError):
            load_batch_fn(bad)


def test_task_scene_and_fingerprint():
    cfg = ExperimentConfig(counts=(4, 8), seeds=(1,), overrides={"compression": {"count": 1}})
    t = cfg.tasks()[1]
    assert t.key == "n0008_s001"
    p = t.build_scene().params
    assert (p.simulation.nodes, p.simulation.seed, p.compression.count) == (8, 1, 1)
    same = ExperimentConfig(counts=(5,), seeds=(1, 2, 3), overrides={"compression": {"count": 1}}, device="cuda")
    assert cfg.fingerprint() == same.fingerprint()  # counts, seeds, device: the same population
    assert cfg.fingerprint() != ExperimentConfig(counts=(4,), seeds=(1,)).fingerprint()


def _record(task: Task, fingerprint: str, **extra) -> dict:
    return {"schema": SCHEMA, "complete": True, "fingerprint": fingerprint, "task": task.as_dict(), **extra}


def test_store_resume_rules(tmp_path):
    cfg = ExperimentConfig(counts=(4, 5), seeds=(1,))
    store = ResultsStore(tmp_path / "res")
    fp = store.open(cfg, resume=False)
    t4, t5 = cfg.tasks()
    path = store.write(_record(t4, fp))
    assert path.name == "n0004_s001.json" and json.loads(path.read_text())["complete"] is True
    assert not list(store.runs.glob(".*.tmp"))  # the temporary file was renamed
    assert store.is_done(t4, fp) and not store.is_done(t5, fp)
    with pytest.raises(OutputError, match="--resume"):
        store.open(cfg, resume=False)  # finished runs are never overwritten by a fresh start
    with pytest.raises(OutputError, match="other parameters"):
        store.open(ExperimentConfig(counts=(4,), seeds=(1,), overrides={"compression": {"count": 1}}), resume=True)
    assert store.open(cfg, resume=True) == fp
    # a half-written or foreign file is not done: moved aside, never deleted
    store.path(t5).write_text('{"complete": tr')
    assert [t.key for t in store.pending(cfg.tasks(), fp)] == ["n0005_s001"]
    assert not store.path(t5).exists() and len(list((store.runs / "stale").iterdir())) == 1
    assert [r["task"]["nodes"] for r in store.records(fp)] == [4]


def test_means_and_tables(tmp_path):
    rows = [{"nodes": 8, "seed": s, "state": "after_compression", "springs": e, "converged": True,
             "compression_tension_ratio": r, "phase": "done"}
            for s, e, r in ((1, 12, 1.0), (2, 14, None), (3, 16, 2.0))]
    (m,) = mean_rows(rows)
    assert m["runs"] == 3 and m["springs"] == 14 and m["converged"] == 1.0
    assert m["compression_tension_ratio"] == 1.5  # the run without a ratio is left out
    assert m["springs_std"] == pytest.approx(2.0)
    csv_path, json_path = write_table(tmp_path, "t", rows)
    lines = csv_path.read_text().splitlines()
    assert lines[0].split(",")[:4] == ["nodes", "seed", "state", "springs"] and len(lines) == 4
    assert lines[2].split(",")[5] == ""  # None -> empty cell
    assert json.loads(json_path.read_text())[1]["compression_tension_ratio"] is None


def _synthetic(n_counts: int, laman_excess: int) -> Dataset:
    counts = list(range(10, 10 + 10 * n_counts, 10))
    runs, means = [], []
    for n in counts:
        for state in ("before_compression", "after_compression"):
            row = {"nodes": n, "seed": 1, "state": state, "springs": 3 * n - 6 + laman_excess,
                   "laman_excess": laman_excess, "mean_length": 1000 / n ** (1 / 3),
                   "mean_abs_deviation_pct": 5.0 - n / 100, "average_valence": 2 + math.log(n)}
            runs.append(row)
            means.append({**row, "runs": 1})
    return Dataset(runs=runs, means=means, logs={})


def test_statements_agree_differ_or_say_why_not():
    verdicts = {v.key: v for v in check_statements(_synthetic(8, 4))}
    assert verdicts["laman"].verdict == "agrees"
    assert verdicts["connections_linear"].verdict == "agrees"
    assert verdicts["length_decreases"].verdict == "agrees"
    assert verdicts["valence_log"].verdict == "agrees"
    assert verdicts["connections_between"].verdict == "not testable"  # no references
    assert "no engineered references" in verdicts["connections_between"].measured
    assert verdicts["deviation_spread"].verdict == "not testable"  # one seed
    assert check_statements(_synthetic(8, -1))[0].verdict == "differs"
    few = {v.key: v for v in check_statements(_synthetic(3, 4))}
    assert few["connections_linear"].verdict == "not testable"
    assert all(v.verdict in ("agrees", "differs", "not testable") and v.criterion for v in few.values())


def test_a_difference_carries_its_class_and_an_agreement_none():
    from warp_lattice.experiment.explanations import CLASSES, EXPLANATIONS, Explanation
    from warp_lattice.experiment.report import verdict_table, why_lines

    differs = check_statements(_synthetic(8, -1))[0]
    assert differs.verdict == "differs" and differs.why.startswith("(c) ") and "Appendix I.9" in differs.why
    agrees = {v.key: v for v in check_statements(_synthetic(8, 4))}["laman"]
    assert agrees.verdict == "agrees" and agrees.why == ""
    assert all(e.kind in CLASSES and e.reason and e.evidence for e in EXPLANATIONS.values())
    with pytest.raises(ValueError, match="explanation class 'e'"):
        Explanation("e", "x", "y")
    table = verdict_table([differs, agrees])
    assert table[0].endswith("| Why it differs |") and "(c) " in table[2] and table[3].endswith("|  |")
    assert "- (c) the thesis disagrees with itself: 1" in why_lines([differs, agrees])


def test_every_difference_in_the_committed_report_has_an_explanation():
    """docs/experiment: no statement differs without a class and the experiment behind it."""
    import csv

    from warp_lattice.experiment.explanations import EXPLANATIONS
    from warp_lattice.experiment.statements import STATEMENTS

    rows = list(csv.DictReader(open(Path(__file__).parents[1] / "docs" / "experiment" / "statements.csv")))
    assert [r["key"] for r in rows] == [s[0] for s in STATEMENTS]
    assert set(EXPLANATIONS) <= {s[0] for s in STATEMENTS}
    unexplained = [r["key"] for r in rows if r["verdict"] == "differs" and r["key"] not in EXPLANATIONS]
    assert not unexplained


def test_worker_devices(monkeypatch):
    monkeypatch.setenv("WARP_LATTICE_DEVICE", "cuda:3")
    assert worker_device("cuda") == "cuda:3" and worker_device("cpu") == "cpu" and worker_device("cuda:1") == "cuda:1"
    monkeypatch.delenv("WARP_LATTICE_DEVICE")
    assert worker_device("cuda") == "cuda"
    assert local_devices("cpu", None) == ["cpu"]  # one worker per device by default
    assert local_devices("cpu", 3) == ["cpu"] * 3


def test_a_failed_analysis_keeps_the_run(monkeypatch):
    """A lattice the analysis cannot take gives a record with the error, not a lost batch."""
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.experiment import record
    from warp_lattice.experiment.tasks import Task

    task = Task("cube", 8, 1, {"compression": {"count": 0}})
    result = simulate(task.build_scene(), "cpu", handle_signals=False)
    assert result.states

    def broken(*_a, **_k):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(record, "analyze_lattice", broken)
    rec = record.run_record(task, result, ExperimentConfig(counts=(8,), seeds=(1,)), "cpu", "f")
    assert rec["converged"] and set(rec["analysis_errors"]) == set(result.states)
    assert "LinAlgError" in rec["analysis_errors"]["before_compression"]


def test_a_faulted_run_is_not_recorded_as_complete():
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.experiment import record
    from warp_lattice.experiment.tasks import Task

    task = Task("cube", 8, 1, {"simulation": {"max_iterations": 20}})
    result = simulate(task.build_scene(), "cpu", handle_signals=False)
    result.fault = {"kind": "non_finite", "iteration": 20, "message": "non-finite positions"}
    rec = record.run_record(task, result, ExperimentConfig(counts=(8,), seeds=(1,)), "cpu", "f")
    assert rec["complete"] is False and rec["fault"]["kind"] == "non_finite" and "states" not in rec


def test_local_workers_share_the_cores_for_blas():
    from warp_lattice.experiment.cluster import DEVICE_ENV, worker_env

    one_gpu = worker_env("cuda:0", 1, cpus=16)
    assert one_gpu[DEVICE_ENV] == "cuda:0" and one_gpu["OPENBLAS_NUM_THREADS"] == "16"
    assert worker_env("cpu", 2, cpus=2)["OMP_NUM_THREADS"] == "1"
    assert worker_env("cpu", 4, cpus=2)["MKL_NUM_THREADS"] == "1"


def test_the_report_names_the_pace():
    from warp_lattice.experiment.report import _pace_line
    from warp_lattice.scene.params import Params

    d = Params().replace(controller={"pace": "spacing"}).to_dict()
    line = _pace_line(d["controller"], d["compression"])
    assert line.startswith("- Pace: `spacing` (l0 0.001 s, equilibrium speed 0.0001 s and pad 0.01 s")
    d = Params().to_dict()
    assert "the thesis's" in _pace_line(d["controller"], d["compression"])
    assert _pace_line(d["controller"], d["compression"]).endswith("or faster (the thesis's test).")
    d = Params().replace(controller={"pace": "spacing", "still_fraction": 0.1}).to_dict()
    assert _pace_line(d["controller"], d["compression"]).endswith(
        "Still: at most floor(0.1 N) nodes moving at the equilibrium speed or faster "
        "(`controller.still_fraction = 0.1`), not the thesis's no node.")
    d = Params().replace(controller={"pace": "spacing", "still_fraction": 0.1, "still_fraction_between": 0.4}).to_dict()
    assert _pace_line(d["controller"], d["compression"]).endswith(
        "not the thesis's no node. In the holds and the relaxes before the last: at most floor(0.4 N) nodes "
        "(`controller.still_fraction_between = 0.4`).")


def test_the_report_says_why_a_braced_run_is_not_rigid():
    from warp_lattice.experiment.report import _bracing_lines

    rigid = {"braced": True, "mechanisms_before": 1, "added": 1, "rigid": True, "lengths_rel": [1.3]}
    flat = {"braced": True, "mechanisms_before": 1, "added": 0, "rigid": False, "lengths_rel": [],
            "unbraced_reason": "all_joined"}
    (line,) = _bracing_lines([{"bracing": rigid}, {"bracing": flat}, {"bracing": dict(flat)}])
    assert "1 of 3 rigid after (not: 2 runs: every pair of its moving nodes within reach is a strut already" in line
    (line,) = _bracing_lines([{"bracing": rigid}])
    assert line.endswith("1 of 1 rigid after.")


def test_an_ablation_store_without_runs_is_one_line(tmp_path):
    from warp_lattice.errors import OutputError
    from warp_lattice.experiment.outputs import reference_population

    with pytest.raises(OutputError, match="no complete runs in the store"):
        reference_population(tmp_path)


def test_the_automatic_batch_size_by_device():
    """worlds: one batch per GPU worker, about ten per CPU worker (a batch steps until its longest world ends); each:
    one run a batch; never above MAX_AUTO_BATCH."""
    from warp_lattice.experiment.runner import CPU_BATCHES_PER_WORKER, MAX_AUTO_BATCH, _auto_batch_size

    class Client:
        def __init__(self, workers):
            self.workers = workers

        def scheduler_info(self):
            return {"workers": {f"w{k}": {} for k in range(self.workers)}}

    assert _auto_batch_size(simulate_worlds, 410, Client(2), "cuda") == 205
    assert _auto_batch_size(simulate_worlds, 410, Client(2), "cpu") == -(-410 // (2 * CPU_BATCHES_PER_WORKER)) == 21
    tasks = ExperimentConfig(counts=tuple(range(4, 86)), seeds=(1, 2, 3, 4, 5)).tasks()
    assert len(make_batches(tasks, 21, mix_counts=True)) == 20  # ceil(410 / 21): about ten a worker
    assert _auto_batch_size(simulate_worlds, 7, Client(2), "cpu") == 1
    assert _auto_batch_size(simulate_each, 410, Client(2), "cpu") == 1
    assert _auto_batch_size(simulate_worlds, 10**6, Client(1), "cuda:0") == MAX_AUTO_BATCH


def test_a_local_cluster_closes_with_its_workers_hushed():
    """Its workers' distributed loggers go to CRITICAL before it closes (a heartbeat meeting the closing scheduler
    printed a traceback after a complete experiment); a client of someone else's scheduler is only closed."""
    log = logging.getLogger("distributed")
    level = log.level
    try:
        client, cluster = open_client(None, ["cpu"], processes=False)
        assert client.submit(abs, -3).result() == 3 and log.level != logging.CRITICAL
        close_local(client, cluster)
        assert log.level == logging.CRITICAL and client.status == "closed" and cluster.status.name == "closed"
    finally:
        log.setLevel(level)

    class Theirs:
        ran, closed = [], False

        def run(self, fn):
            self.ran.append(fn)

        def close(self):
            self.closed = True

    theirs = Theirs()
    close_local(theirs, None)
    assert theirs.closed and theirs.ran == []
