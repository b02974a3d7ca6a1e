"""One run stepped from captured graphs (GraphStepper): the same lattice, bit for bit, as the plain Stepper, and
checkpoints that resume across the two."""

import json

import pytest
from run_helpers import cube as short_cube
from run_helpers import same_result

from warp_lattice import simulate
from warp_lattice.cli import main
from warp_lattice.errors import ParamError
from warp_lattice.simulate import CheckpointPolicy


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


def test_graph_stepping_needs_the_verlet_gather_pass():
    with pytest.raises(ParamError, match="Verlet gather pass"):
        simulate(cube(force_pass="scatter"), "cpu", graph=True)
    with pytest.raises(ParamError, match="verlet_skin = 0"):
        simulate(cube(verlet_skin=0.0), "cpu", graph=True)
    assert simulate(cube(iterations=50, force_pass="scatter"), "cpu").stepping == "launches"


def test_auto_steps_from_graphs_on_the_cpu_only():
    assert simulate(cube(iterations=20), "cpu").stepping == "graphs"
    assert simulate(cube(iterations=20, force_pass="scatter"), "cpu").stepping == "launches"


def test_cli_graph_flag(tmp_path, capsys):
    report = tmp_path / "r.json"
    assert main(["run", "cube", "-n", "20", "--compressions", "0", "--graph", "on", "--report", str(report),
                 "-q"]) == 0
    assert json.loads(report.read_text())["stepping"] == "graphs"
    assert "(graphs)" in capsys.readouterr().out
