"""Every package the code imports is declared (pyproject.toml), and the default install's paths need no extra.

CI runs in a virtual environment built from nothing (.ci/run), so an undeclared dependency fails there; these
tests say which one, and cover what trimesh imports only at run time (networkx, charset_normalizer).
"""

import ast
import importlib.metadata
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = [p for folder in ("warp_lattice", "kernels") for p in sorted((ROOT / folder).rglob("*.py"))]
ALIASES = {"pxr": "usd-core", "warp": "warp-lang", "mpl_toolkits": "matplotlib", "distributed": "dask",
           "tomli": "tomli", "bpy": "bpy", "mathutils": "bpy"}
"""Import name -> the distribution pyproject.toml declares for it (where the two differ)."""
EXTRAS_ONLY = ("matplotlib", "mpl_toolkits", "distributed", "dask")
"""Imported only by the measurements, the figures and the experiment (extras analysis and experiment)."""


def _pyproject():
    try:
        import tomllib
    except ModuleNotFoundError:
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _imported_modules() -> dict[str, set[str]]:
    """Top-level module name -> the files that import it (absolute imports of anything but the stdlib; tomllib is
    the stdlib's from 3.11, and tomli, declared for 3.10, stands in for it before)."""
    found: dict[str, set[str]] = {}
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ("warp_lattice", "__future__", "tomllib"):
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def test_every_imported_package_is_declared():
    project = _pyproject()
    declared = {_name(r) for r in project["dependencies"]}
    for reqs in project["optional-dependencies"].values():
        declared |= {_name(r) for r in reqs}
    missing = {m: sorted(files) for m, files in _imported_modules().items()
               if ALIASES.get(m, m).lower().replace("_", "-") not in declared}
    assert not missing, f"imported but not declared in pyproject.toml: {missing}"


def test_the_core_imports_only_core_dependencies():
    """Outside the analysis, figures and experiment, nothing imports a package of an extra."""
    core = {_name(r) for r in _pyproject()["dependencies"]}
    extra_files = ("warp_lattice/analysis/", "warp_lattice/figures.py", "warp_lattice/experiment/",
                   "warp_lattice/blender_import.py", "warp_lattice/record/rhino.py",
                   "warp_lattice/scene/rhino_envelope.py", "warp_lattice/view/")
    wrong = {m: sorted(f for f in files if not f.startswith(extra_files))
             for m, files in _imported_modules().items() if ALIASES.get(m, m).lower().replace("_", "-") not in core}
    wrong = {m: f for m, f in wrong.items() if f}
    assert not wrong, f"core modules import packages of an extra: {wrong}"


def test_trimesh_run_time_needs_are_declared():
    """trimesh imports these only when a mesh is repaired or a text mesh is read: nothing above sees them."""
    requires = {_name(r) for r in _pyproject()["dependencies"]}
    assert {"networkx", "charset-normalizer"} <= requires
    installed = importlib.metadata.requires("warp_lattice") or []
    core = {_name(r) for r in installed if "extra ==" not in r}
    assert {"networkx", "charset-normalizer", "trimesh"} <= core, "reinstall: pip install -e '.[test,analysis]'"


def test_repair_and_text_meshes_work_in_the_default_install(tmp_path):
    """--repair (winding fix, hole filling) and an ASCII STL with the extras' packages made unimportable."""
    script = textwrap.dedent(f"""
        import sys
        for name in {EXTRAS_ONLY!r}:
            sys.modules[name] = None  # import fails, as in `pip install -e .`
        import numpy as np, trimesh
        from warp_lattice.scene.envelope import load_envelope
        from warp_lattice.scene.mesh_checks import repair_mesh
        box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
        holed = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)
        done = repair_mesh(holed)
        assert holed.is_watertight and any("filled holes" in d for d in done), done
        flipped = box.faces.copy()
        flipped[:3] = flipped[:3, ::-1]
        wound = trimesh.Trimesh(box.vertices, flipped, process=False)
        done = repair_mesh(wound)
        assert wound.is_winding_consistent and any("re-wound" in d for d in done), done
        path = {str(tmp_path / "box.stl")!r}
        box.export(path, file_type="stl_ascii")
        env = load_envelope(path)
        assert len(env.faces) == 12
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


@pytest.mark.parametrize("flag", ["winding", "hole"])
def test_repair_from_the_command_line_exits_0(tmp_path, flag):
    """The user's path: `run --repair` on a mesh with a flipped face or a hole runs (a short run, exit 1 = not yet
    converged after its iterations; never a traceback, never exit 2)."""
    import trimesh

    box = trimesh.creation.box(extents=(1000.0, 1000.0, 1000.0))
    faces = box.faces.copy()
    if flag == "winding":
        faces[0] = faces[0, ::-1]
    else:
        faces = faces[1:]
    trimesh.Trimesh(box.vertices, faces, process=False).export(tmp_path / "box.obj")
    (tmp_path / "scene.toml").write_text('[envelope]\nmesh = "box.obj"\n')
    out = subprocess.run([sys.executable, "-m", "warp_lattice.cli", "run", str(tmp_path / "scene.toml"), "--repair",
                          "--nodes", "8", "--max-iterations", "50"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 1, out.stderr[-2000:]
    assert "Traceback" not in out.stderr and "--repair:" in out.stderr
    assert ("re-wound" if flag == "winding" else "filled holes") in out.stderr


def test_a_failing_hole_fill_is_one_line_not_a_traceback(tmp_path, capsys, monkeypatch):
    """Should trimesh's hole filling raise (networkx missing, a broken mesh), --repair says so and the run stops
    with the defect in one line and exit 2, not a traceback and exit 1."""
    import trimesh

    from warp_lattice.cli import main

    def broken(mesh):
        raise ModuleNotFoundError("No module named 'networkx'")

    monkeypatch.setattr(trimesh.repair, "fill_holes", broken)
    box = trimesh.creation.box(extents=(1000.0, 1000.0, 1000.0))
    trimesh.Trimesh(box.vertices, box.faces[1:], process=False).export(tmp_path / "box.obj")
    (tmp_path / "scene.toml").write_text('[envelope]\nmesh = "box.obj"\n')
    code = main(["run", str(tmp_path / "scene.toml"), "--repair", "--nodes", "8", "--max-iterations", "10"])
    err = capsys.readouterr().err
    assert code == 2 and "could not fill the holes (ModuleNotFoundError" in err
    assert "not watertight even after --repair" in err and "Traceback" not in err
