"""Parameters and environment, case by case: one error line and exit 2, checked before any kernel runs."""

from pathlib import Path

import numpy as np
import pytest

from warp_lattice.cli import main
from warp_lattice.errors import LatticeError, MemoryLimitError, ParamError
from warp_lattice.scene.memory import check_memory, estimate
from warp_lattice.scene.params import ControllerParams, Params, SimulationParams
from warp_lattice.scene.registry import load_scene


def one_error(capsys, *args) -> str:
    code = main(["run", *map(str, args), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("warp-lattice: error: "), err
    return lines[0].removeprefix("warp-lattice: error: ")


def scene_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(body)
    return path


@pytest.mark.parametrize("body,expect", [
    ("[simulation]\nc_D = nan\n", "simulation.c_D must be finite, got nan"),
    ("[simulation]\ndamping = inf\n", "simulation.damping must be finite, got inf"),
    ("[controller]\nl0_step = -inf\n", "controller.l0_step must be finite"),
    ("[controller]\nl0_step = 1e30\n", "controller.l0_step = 1e+30 must lie in (0, 0.1] (relative to L)"),
    ("[controller]\nv_eps = 0.5\n", "controller.v_eps = 0.5 must lie in (0, 0.1] (relative to L)"),
    ("[controller]\nbreaker_max_steps = 1e300\n", "controller.breaker_max_steps = 1e+300 must be at most 1000"),
    ("[simulation]\ndamping = 0.0\n", "simulation.damping = 0.0 must lie in (0, 1]"),
    ("[simulation]\ndamping = 1.5\n", "simulation.damping = 1.5 must lie in (0, 1]"),
    ("[simulation]\nc_D = 1.4143\n", "simulation.c_D = 1.4143 must lie in (1, sqrt 2)"),
    ("[controller]\nvalence_min = 8\nvalence_max = 6\n", "controller.valence_min = 8 is above controller.valence_max"),
    ("[simulation]\nseed = -1\n", "simulation.seed = -1 must be >= 0"),
    ("[simulation]\nnodes = 3000000000\n", "is above 2147483647 (int32 node indices)"),
    ("[output]\nevery = 0\n", "output.every = 0 must be at least 1"),
    ("[envelope]\nup_axis = \"w\"\n", "envelope.up_axis = 'w' must be x, y or z"),
    ("[compression]\ndepth = 1.0\n", "compression.depth = 1.0 must lie in (0, 1)"),
    ("[simulation]\nforce_pas = \"gather\"\n", "unknown key simulation.force_pas (did you mean 'force_pass'?)"),
])
def test_bad_values_in_a_scene_file(tmp_path, capsys, body, expect):
    assert expect in one_error(capsys, scene_file(tmp_path, body))


@pytest.mark.parametrize("kwargs,expect", [
    ({"nodes": "ten"}, "simulation.nodes must be int, got str 'ten'"),
    ({"c_D": float("nan")}, "simulation.c_D must be finite"),
    ({"edge_capacity_per_node": float("inf")}, "must be finite"),
    ({"damping": True}, "simulation.damping must be float, got bool"),
    ({"nodes": None}, "simulation.nodes must be int, got NoneType"),
])
def test_direct_construction_is_checked_like_toml(kwargs, expect):
    with pytest.raises(ParamError, match=expect.replace("(", r"\(").replace(")", r"\)")):
        SimulationParams(**kwargs)


def test_numpy_scalars_are_accepted():
    p = SimulationParams(nodes=np.int64(7), damping=np.float32(0.5), seed=np.uint8(3))
    assert (p.nodes, p.damping, p.seed) == (7, 0.5, 3) and type(p.nodes) is int and type(p.damping) is float
    assert ControllerParams(valence_max=np.int32(11)).valence_max == 11


def test_replace_is_checked():
    with pytest.raises(ParamError, match="simulation.damping"):
        Params().replace(simulation={"damping": float("nan")})


# --- memory --------------------------------------------------------------------------------------------------------


def test_too_many_nodes_for_the_memory(capsys, monkeypatch):
    monkeypatch.setattr("warp_lattice.scene.memory.host_available", lambda: 64.0 * 2**30)  # any machine: 64 GiB free
    msg = one_error(capsys, "cube", "--nodes", "130000000")  # under the 2^27 nodes a lattice holds
    assert msg.startswith("simulation.nodes = 130000000 needs about") and "is free: at most about" in msg
    assert "bytes a node" in msg


def test_memory_limit_names_the_largest_n():
    params = Params().replace(simulation={"nodes": 100_000})
    per_node = estimate(params, 1.0)
    with pytest.raises(MemoryLimitError) as info:
        check_memory(params, 1.0, "cpu", host_free=50e6)
    fits = int(0.9 * 50e6 / (per_node.device_per_node + per_node.host_per_node))
    assert f"at most about {fits:,} nodes fit" in str(info.value)
    check_memory(params.replace(simulation={"nodes": fits}), 1.0, "cpu", host_free=50e6)


def test_memory_limit_names_an_outsize_edge_capacity():
    """A spring buffer reserved far beyond need is named as the cause, not the node count."""
    params = Params().replace(simulation={"nodes": 50, "edge_capacity_per_node": 1e12})
    with pytest.raises(MemoryLimitError, match=r"simulation.edge_capacity_per_node = 1e\+12 reserves"):
        check_memory(params, 1.0, "cpu", host_free=64.0 * 2**30)
    with pytest.raises(MemoryLimitError) as plain:  # the default capacity: the count alone
        check_memory(Params().replace(simulation={"nodes": 100_000}), 1.0, "cpu", host_free=50e6)
    assert "edge_capacity_per_node" not in str(plain.value)


def test_device_memory_is_checked_on_cuda():
    class FakeCuda:
        is_cuda = True
        free_memory = 1e9

        def __str__(self):
            return "cuda:0"

    params = Params().replace(simulation={"nodes": 20_000_000})
    with pytest.raises(MemoryLimitError, match="of memory on cuda:0"):
        check_memory(params, 1.0, FakeCuda(), host_free=1e15)
    with pytest.raises(MemoryLimitError, match="of host memory"):
        check_memory(params, 1.0, FakeCuda(), host_free=1e9, device_free=1e15)


def test_a_thin_envelope_needs_more_sampling_memory():
    p = Params()
    thin, full = estimate(p, 0.01), estimate(p, 1.0)  # the sampling's candidates: 1.2 / fill a node (16 B each)
    assert thin.device_per_node - full.device_per_node == pytest.approx(19.2 * (100 - 1))
    assert thin.device_per_node > 4 * full.device_per_node and thin.host_per_node > full.host_per_node


# --- environment and the reliability flags -------------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["--checkpoint-every", "--check-every"])
def test_reliability_flags_must_be_positive(capsys, flag):
    assert one_error(capsys, "cube", flag, "0") == f"{flag} = 0 must be at least 1"


@pytest.mark.parametrize("path,expect", [
    ("missing/c.npz", "does not exist"),
    ("c.json", "must end in one of .npz"),
])
def test_unwritable_checkpoint_is_found_before_the_run(tmp_path, capsys, path, expect):
    msg = one_error(capsys, "cube", "--checkpoint", tmp_path / path, "--checkpoint-every", "10")
    assert expect in msg


def test_resume_from_a_missing_file(tmp_path, capsys):
    msg = one_error(capsys, "cube", "--resume", tmp_path / "nope.npz")
    assert "nope.npz" in msg and "does not exist" in msg


@pytest.mark.parametrize("content", [b"", b"not a zip at all", b"PK\x03\x04garbage"])
def test_resume_from_a_broken_file(tmp_path, capsys, content):
    (tmp_path / "bad.npz").write_bytes(content)
    msg = one_error(capsys, "cube", "--resume", tmp_path / "bad.npz")
    assert "bad.npz" in msg and "cannot be read" in msg


def test_resume_from_an_npz_that_is_not_a_checkpoint(tmp_path, capsys):
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    msg = one_error(capsys, "cube", "--resume", tmp_path / "other.npz")
    assert "is not a warp_lattice checkpoint" in msg


def test_lattice_error_is_the_base_of_every_error():
    import warp_lattice.errors as errors

    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)]
    assert len(classes) >= 9 and all(issubclass(c, LatticeError) for c in classes)


def test_scene_files_still_load():
    for name in ("cube", "sphere", "torus", "tetrahedron", "dumbbell"):
        assert load_scene(name).params.simulation.nodes >= 1


def test_a_batch_reads_the_free_memory_once(monkeypatch):
    """Twelve scenes of a batch: one query of free memory for all of them (a CUDA query can take 0.2 s; the
    410-run population spent 80 s of 135 s on an H200 asking once per world), and it is what their checks use."""
    from warp_lattice.engine import worlds
    from warp_lattice.scene import memory

    asked = []
    monkeypatch.setattr(memory, "host_available", lambda: asked.append("host") or 64.0 * 2**30)
    monkeypatch.setattr(memory, "device_available", lambda dev: asked.append("device") or None)
    scenes = [load_scene("cube").replace(simulation={"nodes": 10 + k}) for k in range(12)]
    dev, envelopes = worlds.checked(scenes, "cpu")
    assert asked == ["host", "device"] and len(envelopes) == 12
    monkeypatch.setattr(memory, "host_available", lambda: 1e3)  # too little for any of them: each check sees it
    with pytest.raises(MemoryLimitError, match="of memory on cpu"):
        worlds.checked(scenes, "cpu")
