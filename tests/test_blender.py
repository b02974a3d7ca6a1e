"""Blender renders the README's first output as the coloured lattice, with no box over it.

Blender as a module (``bpy``, the ``blender`` extra) pins numpy < 2 and exists for one Python version, so it
lives in an environment of its own: ``WARP_LATTICE_BLENDER_PYTHON`` names its interpreter (.ci/run sets it), or
this interpreter is used where it imports bpy. Without either the tests are skipped. The render (Cycles on the
CPU, 320x240, 16 samples) runs in a subprocess: bpy and usd-core each bring their own USD libraries.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from warp_lattice.cli import main

SCRIPT = Path(__file__).resolve().parent.parent / "warp_lattice" / "blender_import.py"
BLENDER_PYTHON = os.environ.get("WARP_LATTICE_BLENDER_PYTHON") or (
    sys.executable if importlib.util.find_spec("bpy") else None)

needs_blender = pytest.mark.skipif(BLENDER_PYTHON is None, reason="no bpy: pip install bpy (Python 3.11) in a "
                                                                  "venv, WARP_LATTICE_BLENDER_PYTHON=its python")


@pytest.fixture(scope="module")
def cube100(tmp_path_factory):
    """The README's first command: the cube, 100 nodes, seed 1, to cube100.usda."""
    folder = tmp_path_factory.mktemp("blender")
    usd = folder / "cube100.usda"
    assert main(["run", "cube", "--nodes", "100", "--seed", "1", "--out", str(usd), "--report",
                 str(folder / "cube100.json"), "--quiet"]) == 0
    return usd


def blender(usd: Path, png: Path, *flags: str) -> dict:
    """Run blender_import.py on ``usd`` with Blender; returns its JSON line."""
    out = subprocess.run([BLENDER_PYTHON, str(SCRIPT), str(usd), "--render", str(png), *flags],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:] + out.stdout[-3000:]
    line = next(x for x in out.stdout.splitlines() if x.startswith("warp_lattice_blender: "))
    return json.loads(line.split(": ", 1)[1])


def colours(png: Path) -> dict:
    """Shares of the image: coloured pixels (by their strongest channel) and flat light grey ones (a grey box)."""
    import matplotlib.image

    im = matplotlib.image.imread(str(png))[..., :3].astype(float)
    saturation = im.max(axis=-1) - im.min(axis=-1)
    coloured = saturation > 0.2
    strongest = im.argmax(axis=-1)
    return {"coloured": float(coloured.mean()), "grey": float(((saturation < 0.06) & (im.min(axis=-1) > 0.25)).mean()),
            **{name: int((coloured & (strongest == k)).sum()) for k, name in enumerate("rgb")}}


@pytest.mark.blender
@needs_blender
def test_a_render_of_the_default_import_shows_the_coloured_lattice(cube100, tmp_path):
    info = blender(cube100, tmp_path / "cube100.png")
    objects = info["objects"]
    assert objects["Struts"]["type"] == "CURVES" and objects["Nodes"]["type"] == "POINTCLOUD"
    assert objects["Struts"]["materials"] == objects["Nodes"]["materials"] == ["Lattice"]  # the file's material
    assert "Envelope" not in objects  # a guide: not imported by default, not rendered over the lattice
    assert not any(name.startswith(("before_compression", "after_compression", "States")) for name in objects)
    assert info["frame"] == info["frames"][1] > 0  # the last sample: the lattice after its compressions
    c = colours(tmp_path / "cube100.png")
    assert c["coloured"] > 0.02 and min(c["r"], c["g"], c["b"]) > 100, c  # red, green and blue struts
    assert c["grey"] < 0.05, c  # no grey box


@pytest.mark.blender
@needs_blender
def test_with_the_envelope_the_lattice_still_shows(cube100, tmp_path):
    info = blender(cube100, tmp_path / "guide.png", "--guide")
    assert info["objects"]["Envelope"]["materials"] == ["Envelope"]
    assert info["materials"]["Envelope"] == pytest.approx(0.15, abs=1e-3)  # translucent
    c = colours(tmp_path / "guide.png")
    assert c["coloured"] > 0.02 and min(c["r"], c["g"], c["b"]) > 50, c


@pytest.mark.blender
@needs_blender
def test_the_states_come_in_hidden_when_asked(cube100, tmp_path):
    out = subprocess.run([BLENDER_PYTHON, str(SCRIPT), str(cube100), "--states", "--frame", "0"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads(next(x for x in out.stdout.splitlines() if x.startswith("warp_lattice_blender: ")).split(
        ": ", 1)[1])
    objects = info["objects"]
    assert {"before_compression", "after_compression"} <= set(objects)
    saved = {"before_compression", "after_compression"} | ({"braced"} & set(objects))  # the rigid frame, when saved
    states = [name for name in objects if name.startswith(("Nodes.", "Struts."))]
    assert len(states) == 2 * len(saved) and all(objects[name]["hidden"] for name in states)
    assert not objects["Struts"]["hidden"] and info["frame"] == 0


def test_the_script_needs_nothing_but_blender():
    """blender_import.py runs inside Blender's own Python: it imports no package of this project and nothing that
    Blender lacks."""
    import ast

    tree = ast.parse(SCRIPT.read_text())
    modules = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert modules <= {"__future__", "argparse", "json", "sys", "bpy", "mathutils"}, modules
