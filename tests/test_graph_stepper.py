"""One run stepped from captured graphs or kernel by kernel: the same lattice, bit for bit, and checkpoints that
resume across the two; a skin of 0 (the list rebuilt every iteration) too."""

import json

import pytest
from run_helpers import cube as short_cube
from run_helpers import same_result

from warp_lattice import simulate
from warp_lattice.cli import main
from warp_lattice.engine.simulate import CheckpointPolicy
from warp_lattice.errors import ParamError


def cube(n=30, iterations=7000, every=250, **simulation):
    return short_cube(n, iterations, every, **simulation)


@pytest.fixture(scope="module")
def plain_run():
    return simulate(cube(), "cpu", graph=False)


def test_graphs_give_the_plain_lattice(device):
    """Growth, the first equilibrium (5,726) and pad travel (7,000 iterations, 30 nodes): every sample identical."""
    plain = simulate(cube(), device, graph=False)
    graphs = simulate(cube(), device, graph=True)
    assert plain.stepping == "launches" and graphs.stepping == "graphs"
    assert "before_compression" in graphs.states
    same_result(plain, graphs)


def test_graphs_through_a_complete_run():
    a = simulate(cube(n=20, iterations=100000), "cpu", graph=False)
    b = simulate(cube(n=20, iterations=100000), "cpu", graph=True)
    assert a.converged and b.converged
    same_result(a, b)


@pytest.mark.parametrize("first,second", [(True, False), (False, True)])
def test_a_checkpoint_resumes_across_the_two(tmp_path, plain_run, first, second):
    path = tmp_path / "run.ckpt"
    part = simulate(cube(iterations=6100), "cpu", checkpoint=CheckpointPolicy(path, every=0, at_end=True),
                    graph=first)
    assert part.iterations == 6100 and not part.converged
    rest = simulate(cube(), "cpu", resume=path, graph=second)
    same_result(plain_run, rest)


def test_a_skin_of_zero_gives_the_same_lattice(device):
    """verlet_skin = 0 rebuilds the candidate list every iteration: the same springs, so the same lattice."""
    a = simulate(cube(iterations=3000), device)
    b = simulate(cube(iterations=3000, verlet_skin=0.0), device, graph=False)
    assert b.stepping == "launches"
    same_result(a, b)


def test_graphs_by_default_and_the_scatter_pass_refused():
    assert simulate(cube(iterations=20), "cpu").stepping == "graphs"
    with pytest.raises(ParamError, match="no longer offered"):
        cube(force_pass="scatter")


def test_cli_graph_flag(tmp_path, capsys):
    report = tmp_path / "r.json"
    assert main(["run", "cube", "-n", "20", "--compressions", "0", "--graph", "on", "--report", str(report),
                 "-q"]) == 0
    assert json.loads(report.read_text())["stepping"] == "graphs"
    assert "(graphs)" in capsys.readouterr().out
