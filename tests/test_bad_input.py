"""Bad input: exit status 2 and exactly one line on stderr, ``warp-lattice: error: ...``, naming the problem."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import warp as wp

from warp_lattice import load_scene
from warp_lattice.cli import main


def write_obj(path: Path, vertices, faces) -> Path:
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in vertices)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    return path


def write_scene(folder: Path, mesh: str | None = None, body: str = "") -> Path:
    path = folder / "scene.toml"
    path.write_text((f'[envelope]\nmesh = "{mesh}"\n' if mesh else "") + body)
    return path


def one_error(capsys, *args) -> str:
    """Run the CLI; assert exit 2 and a single error line; return that line's message."""
    code = main(["run", *map(str, args), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("warp-lattice: error: ") and "Traceback" not in err
    return lines[0].removeprefix("warp-lattice: error: ")


BOX = trimesh.creation.box(extents=(100.0, 100.0, 100.0))


def test_mesh_not_watertight(tmp_path, capsys):
    write_obj(tmp_path / "open.obj", BOX.vertices, BOX.faces[:-1])
    msg = one_error(capsys, write_scene(tmp_path, "open.obj"))
    assert "open.obj" in msg and "not watertight" in msg and "3 open edges" in msg


def test_mesh_of_zero_volume(tmp_path, capsys):
    """Two triangles back to back: closed and consistently wound, but flat."""
    write_obj(tmp_path / "flat.obj", [[0, 0, 0], [100, 0, 0], [0, 100, 0]], [[0, 1, 2], [0, 2, 1]])
    msg = one_error(capsys, write_scene(tmp_path, "flat.obj"))
    assert "flat.obj" in msg and "no volume" in msg


def test_flattened_box_names_its_zero_volume(tmp_path, capsys):
    flat = BOX.vertices.copy()
    flat[:, 2] = 0.0
    write_obj(tmp_path / "flatbox.obj", flat, BOX.faces)
    msg = one_error(capsys, write_scene(tmp_path, "flatbox.obj"))
    assert "0 open edges" not in msg and "volume" in msg


@pytest.mark.parametrize("name,content,expect", [
    ("mesh.foo", b"solid\n", "cannot be read"),
    ("mesh.xyz", b"hello\n", "cannot be read"),
    ("noise.stl", bytes(np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8)), "no triangles"),
    ("text.obj", b"this is not\nan obj file\n", "no triangles"),
])
def test_unreadable_mesh(tmp_path, capsys, name, content, expect):
    (tmp_path / name).write_bytes(content)
    msg = one_error(capsys, write_scene(tmp_path, name))
    assert name in msg and expect in msg


def test_empty_mesh_file(tmp_path, capsys):
    (tmp_path / "empty.stl").write_bytes(b"")
    msg = one_error(capsys, write_scene(tmp_path, "empty.stl"))
    assert "empty.stl" in msg and "empty file" in msg


def test_missing_mesh_file(tmp_path, capsys):
    msg = one_error(capsys, write_scene(tmp_path, "nowhere.obj"))
    assert "nowhere.obj" in msg and "does not exist" in msg


@pytest.mark.parametrize("n", ["0", "-3"])
def test_no_nodes(capsys, n):
    assert one_error(capsys, "cube", "--nodes", n) == f"simulation.nodes = {n} must be at least 1"


@pytest.mark.parametrize("n", [1, 3])
def test_too_few_nodes_for_the_valence_band(tmp_path, capsys, n):
    """With n <= valence_min no node can reach the band: refused up front, not 400,000 iterations later."""
    assert one_error(capsys, "cube", "--nodes", n) == (
        f"simulation.nodes = {n} cannot meet controller.valence_min = 3: a node has at most {n - 1} neighbours "
        "(use at least 4 nodes, or a lower valence_min)")
    scene = write_scene(tmp_path, body="[controller]\nvalence_min = 2\n")
    assert "valence_min = 2" in one_error(capsys, scene, "--nodes", 2)
    assert load_scene(scene).replace(simulation={"nodes": 3}).params.simulation.nodes == 3  # 3 > 2: accepted


def test_the_band_check_is_on_the_params_a_run_uses(tmp_path, capsys):
    """A scene file of 3 nodes run with --nodes 200, and overrides in steps, pass through a 3-node stage."""
    from warp_lattice import simulate

    scene = write_scene(tmp_path, body="[simulation]\nnodes = 3\nmax_iterations = 5\n")
    assert main(["run", str(scene), "--nodes", "20", "--quiet"]) == 1, capsys.readouterr().err  # ran, 5 iterations
    stepped = load_scene(scene).replace(simulation={"nodes": 2}).replace(controller={"valence_min": 1})
    assert simulate(stepped, "cpu").iterations == 5


def test_more_nodes_than_one_lattice_holds(capsys):
    msg = one_error(capsys, "cube", "--nodes", 2**27 + 1)
    assert "134,217,729 nodes exceed the 134,217,728" in msg and "int32" in msg


def test_unknown_device(capsys):
    msg = one_error(capsys, "cube", "--device", "foo")
    assert "'foo'" in msg and "cpu, cuda or cuda:N" in msg


@pytest.mark.skipif(wp.get_cuda_device_count() > 0, reason="this machine has a GPU")
@pytest.mark.parametrize("name", ["cuda", "cuda:1"])
def test_cuda_without_a_gpu(capsys, name):
    msg = one_error(capsys, "cube", "--device", name)
    assert f"'{name}'" in msg and "no CUDA device" in msg


@pytest.mark.parametrize("option,path,expect", [
    ("--out", "missing/x.usda", "does not exist"),
    ("--report", "missing/r.json", "does not exist"),
    ("--out", "folder.usda", "is a folder"),
    ("--report", "folder.json", "is a folder"),
    ("--out", "lattice.txt", "must end in one of .usda, .usdc, .usd"),
    ("--export", "a_file", "cannot be written"),
    ("--export", "a_file/sub", "cannot be written"),
])
def test_unwritable_output(tmp_path, capsys, option, path, expect):
    (tmp_path / "folder.usda").mkdir()
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "a_file").write_text("x")
    msg = one_error(capsys, "cube", option, tmp_path / path)
    assert expect in msg and str(tmp_path / Path(path).parts[0]) in msg
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("body,expect", [
    ("[simulation]\nnodez = 5\n", "unknown key simulation.nodez (did you mean 'nodes'?)"),
    ("[simulaton]\nnodes = 5\n", "unknown scene key 'simulaton' (did you mean 'simulation'?)"),
    ("[controller]\nvalence_mx = 11\n", "unknown key controller.valence_mx (did you mean 'valence_max'?)"),
])
def test_unknown_toml_key_suggests_the_nearest(tmp_path, capsys, body, expect):
    assert one_error(capsys, write_scene(tmp_path, body=body)) == expect


@pytest.mark.parametrize("body,expect", [
    ('[simulation]\nnodes = "ten"\n', "simulation.nodes must be int, got str 'ten'"),
    ("[simulation]\nnodes = 2.5\n", "simulation.nodes must be int"),
    ("[simulation]\nnodes = true\n", "simulation.nodes must be int, got bool"),
    ("[compression]\ndepth = \"half\"\n", "compression.depth must be float"),
    ("simulation = 3\n", "[simulation] must be a table"),
    ('name = ["a", "b"]\n', "scene key 'name' must be a string, got list"),
    ("description = 3\n", "scene key 'description' must be a string, got int"),
])
def test_wrong_type(tmp_path, capsys, body, expect):
    assert expect in one_error(capsys, write_scene(tmp_path, body=body))


@pytest.mark.parametrize("c_D", ["1.0", "1.5", "0.9"])
def test_c_D_out_of_range(tmp_path, capsys, c_D):
    msg = one_error(capsys, write_scene(tmp_path, body=f"[simulation]\nc_D = {c_D}\n"))
    assert msg == f"simulation.c_D = {c_D} must lie in (1, sqrt 2)"


def test_unknown_scene_name(capsys):
    msg = one_error(capsys, "cbue")
    assert "unknown scene 'cbue'" in msg and "did you mean 'cube'" in msg
    for name in ("cube", "tetrahedron", "sphere", "torus", "dumbbell"):
        assert name in msg


def test_invalid_toml(tmp_path, capsys):
    msg = one_error(capsys, write_scene(tmp_path, body="[simulation\n"))
    assert "scene.toml" in msg and "not valid TOML" in msg


def test_scene_that_is_not_a_toml_text(tmp_path, capsys):
    """A folder named like a scene, a binary file, and a mesh given where the scene goes."""
    (tmp_path / "folder.toml").mkdir()
    assert one_error(capsys, tmp_path / "folder.toml").endswith("folder.toml' is a folder, not a TOML file")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00[simulation]")
    assert one_error(capsys, tmp_path / "binary.toml").endswith("binary.toml' is not a TOML text file (not UTF-8)")
    BOX.export(tmp_path / "box.stl")
    msg = one_error(capsys, tmp_path / "box.stl")
    assert "box.stl' is a mesh, not a scene" in msg and "[envelope]" in msg and "mesh = 'box.stl'" in msg


def test_inverted_winding_is_fixed_with_a_warning(tmp_path, capsys):
    write_obj(tmp_path / "inside_out.obj", BOX.vertices, BOX.faces[:, ::-1])
    report = tmp_path / "r.json"
    code = main(["run", str(write_scene(tmp_path, "inside_out.obj")), "--nodes", "5", "--max-iterations", "30",
                 "--report", str(report), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 1  # not converged in 30 iterations, but it ran
    assert [line for line in err.splitlines() if "warning" in line and "inside_out.obj" in line]
    assert "error" not in err
    assert dict(line.split(None, 1) for line in out.splitlines())["iterations"].strip() == "30"
    assert json.loads(report.read_text())["envelope"]["volume"] == pytest.approx(1e6)


def test_one_line_on_the_real_stderr_in_a_fresh_process(tmp_path):
    """In-process tests miss output of Warp's native code (file descriptor 2); one fresh process sees it."""
    write_obj(tmp_path / "open.obj", BOX.vertices, BOX.faces[:-1])
    proc = subprocess.run([sys.executable, "-m", "warp_lattice.cli", "run", str(write_scene(tmp_path, "open.obj"))],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [proc.stderr.strip()] and proc.stderr.startswith("warp-lattice: error: "), \
        proc.stderr


def test_mesh_path_that_is_a_folder(tmp_path, capsys):
    (tmp_path / "meshes").mkdir()
    msg = one_error(capsys, write_scene(tmp_path, "meshes"))
    assert msg.endswith("meshes' is a folder, not a mesh file")


def test_resume_from_what_is_not_a_checkpoint(tmp_path, capsys):
    """A pickle, a text file named .npz, and a mesh: each named as what it is not, without NumPy's advice."""
    np.savez(tmp_path / "objects.npz", meta=np.array([{"a": 1}], dtype=object))
    (tmp_path / "text.npz").write_text("not a zip\n")
    msg = one_error(capsys, "cube", "--nodes", 10, "--resume", tmp_path / "objects.npz")
    assert msg.endswith("objects.npz' is not a warp_lattice checkpoint (it holds pickled objects)")
    msg = one_error(capsys, "cube", "--nodes", 10, "--resume", tmp_path / "text.npz")
    assert msg.endswith("text.npz' cannot be read: not an .npz archive (truncated, or another kind of file)")
    assert "allow_pickle" not in msg
    msg = one_error(capsys, "cube", "--nodes", 10, "--resume", tmp_path / "box.stl")
    assert msg.endswith("box.stl': a checkpoint is an .npz file (NAME.ckpt.npz)")


@pytest.mark.parametrize("body,words", [
    ("[structure]\nbrace_radius = 0.5\n", "structure.brace_radius = 0.5 must be > 1"),
    ("[structure]\nbrace = \"yes\"\n", "structure.brace must be bool"),
    ("[structure]\nrigidity_method = \"qr\"\n", "structure.rigidity_method = 'qr' must be one of auto, dense, lobpcg"),
    ("[structure]\nbrace_max_radius = 1.2\n", "structure.brace_max_radius = 1.2 must be >= structure.brace_radius"),
    ("[structure]\nbrac = false\n", "unknown key structure.brac (did you mean 'brace'?)"),
])
def test_bad_bracing_parameters(tmp_path, capsys, body, words):
    assert words in one_error(capsys, write_scene(tmp_path, body=body))
