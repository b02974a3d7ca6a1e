"""The engine makes the lattices it made: pinned digests of short runs over the gallery (``bench/reference_runs.py``
wrote ``reference_runs_cpu.json`` and, on an H100, ``reference_runs_cuda.json``), run again and compared bit for bit
on the CPU, and on a CUDA card of the same architecture (another may round differently).

A change meant to change lattices writes the file anew (``python bench/reference_runs.py --device cpu --json
tests/reference_runs_cpu.json``) and says so in its commit.
"""

import importlib.util
import json
from pathlib import Path

import pytest
import warp as wp

HERE = Path(__file__).parent
PINNED = json.loads((HERE / "reference_runs_cpu.json").read_text())["runs"]
CUDA = json.loads((HERE / "reference_runs_cuda.json").read_text())
OLDER = json.loads((HERE / "reference_runs_cpu_older.json").read_text())


def _bench():
    spec = importlib.util.spec_from_file_location("reference_runs", HERE.parent / "bench" / "reference_runs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BENCH = _bench()


def test_the_pinned_runs_are_the_bench_scripts_runs():
    assert [(r["scene"], r["nodes"], r["seed"], r["limit"], r["graph"]) for r in PINNED] == list(BENCH.RUNS)
    for name in ("reference_runs_cpu.json", "reference_runs_cuda.json", "reference_runs_cpu_older.json"):
        assert not json.loads((HERE / name).read_text()).get("partial"), f"{name} was cut short: pin it again"


def test_the_bench_script_writes_its_rows_as_it_goes(tmp_path, monkeypatch):
    """A pin file cut short by a time limit keeps the rows made and says it is partial."""
    rows = iter([{"scene": "cube", "nodes": 8, "seed": 1, "limit": 0, "graph": None, "iterations": 1,
                  "converged": True, "springs": 12, "lattice": "x", "wall_s": 0.1}])

    def one(*args):
        try:
            return next(rows)
        except StopIteration:
            raise KeyboardInterrupt from None  # the time limit

    monkeypatch.setattr(BENCH, "run_one", one)
    out = tmp_path / "pins.json"
    with pytest.raises(KeyboardInterrupt):
        BENCH.main(["--device", "cpu", "--json", str(out)])
    pins = json.loads(out.read_text())
    assert pins["partial"] is True and [r["scene"] for r in pins["runs"]] == ["cube"]


def _id(r: dict) -> str:
    return f"{r['scene']}-{r['nodes']}-{r['seed']}-{r['graph']}"


@pytest.mark.parametrize("pinned", PINNED, ids=[_id(r) for r in PINNED])
def test_a_pinned_run_is_made_again_bit_for_bit(pinned):
    row = BENCH.run_one(pinned["scene"], pinned["nodes"], pinned["seed"], pinned["limit"], pinned["graph"], "cpu")
    assert {k: row[k] for k in BENCH.KEYS} == {k: pinned[k] for k in BENCH.KEYS}


@pytest.mark.parametrize("pinned", OLDER["runs"], ids=[_id(r) for r in OLDER["runs"]])
def test_the_older_behaviour_makes_the_older_lattices_bit_for_bit(pinned):
    """Under ``OLDER_BEHAVIOUR`` (here the strut test without its fade) the engine makes what it made before."""
    assert OLDER["set"] == BENCH.OLDER
    row = BENCH.run_one(pinned["scene"], pinned["nodes"], pinned["seed"], pinned["limit"], pinned["graph"], "cpu",
                        OLDER["set"])
    assert {k: row[k] for k in BENCH.KEYS} == {k: pinned[k] for k in BENCH.KEYS}


@pytest.mark.parametrize("pinned", CUDA["runs"], ids=[_id(r) for r in CUDA["runs"]])
def test_a_pinned_run_is_made_again_on_cuda(device, pinned):
    if not str(device).startswith("cuda"):
        pytest.skip("the CUDA digests are checked on CUDA")
    if wp.get_device(device).arch != CUDA["arch"]:
        pytest.skip(f"the CUDA digests are of sm_{CUDA['arch']} ({CUDA['device_name']})")
    row = BENCH.run_one(pinned["scene"], pinned["nodes"], pinned["seed"], pinned["limit"], pinned["graph"], device,
                        CUDA.get("set"))
    assert {k: row[k] for k in BENCH.KEYS} == {k: pinned[k] for k in BENCH.KEYS}


def test_a_newer_counter_enters_the_digest_only_where_it_fired():
    pinned = dict.fromkeys(BENCH.PINNED_COUNTERS, 3)
    assert BENCH.counters_digest({**pinned, "newer_rule": 0}) == BENCH.counters_digest(pinned)
    assert BENCH.counters_digest({**pinned, "newer_rule": 1}) != BENCH.counters_digest(pinned)
    assert BENCH.counters_digest({**pinned, "lower": 0}) != BENCH.counters_digest(pinned)  # a pinned one always
