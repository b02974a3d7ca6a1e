"""The truss solve against OpenSees: the same model (truss elements, pinned floor, both load cases) built from the
script that ``analyze --opensees`` writes, on generated lattices of 100 and 1,000 nodes and on the engineered
references; node displacements and member forces agree to 1e-6 of their largest values."""

import json
import subprocess
import sys

import numpy as np
import pytest

from warp_lattice import load_scene, simulate
from warp_lattice.analysis.opensees import cross_check, opensees_available, write_opensees
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.truss import solve_truss
from warp_lattice.lattice import Lattice

pytestmark = pytest.mark.skipif(not opensees_available(), reason="openseespy does not import here")
TOLERANCE = 1e-6


def _agrees(result):
    assert not result["mechanism"]
    for case in ("self_weight", "lateral"):
        assert result[case]["max_displacement_m"] > 0 and result[case]["max_abs_force_n"] > 0
        assert result[case]["displacement_rel_error"] < TOLERANCE, (case, result[case])
        assert result[case]["force_rel_error"] < TOLERANCE, (case, result[case])


@pytest.fixture(scope="module", params=[(100, 1), (1000, 2)], ids=lambda p: f"nodes={p[0]}-seed={p[1]}")
def generated(request):
    """A complete run of the cube: the rigid frame it ends with (its final lattice, braced where that had a
    mechanism: a truss solve needs a rigid frame, in either solver)."""
    nodes, seed = request.param
    result = simulate(load_scene("cube").replace(simulation={"nodes": nodes, "seed": seed}), "cpu")
    assert result.converged
    return (result.braced or result.final).lattice


def test_generated_lattices_agree_with_opensees(generated):
    _agrees(cross_check(generated))


@pytest.mark.parametrize("kind", ["fcc", "hcp"])
def test_rigid_references_agree_with_opensees(kind):
    _agrees(cross_check(reference_lattice(kind, 1000.0, per_side=4)))


def test_a_mechanism_is_one_for_opensees_too():
    result = cross_check(reference_lattice("scp", 1000.0, per_side=3))  # no diagonals: zero-energy modes
    assert result["mechanism"] and result["opensees_mechanism"]


def test_a_zero_length_strut_carries_nothing_in_either():
    ref = reference_lattice("fcc", 1000.0, per_side=3)
    twin = len(ref.positions)  # a second node on node 0, joined to it and to node 0's neighbours
    neighbours = ref.edges[(ref.edges == 0).any(axis=1)].max(axis=1)
    edges = np.vstack([ref.edges, [[0, twin]], np.column_stack([neighbours, np.full(len(neighbours), twin)])])
    lattice = Lattice(np.vstack([ref.positions, ref.positions[:1]]), np.sort(edges, axis=1), ref.envelope)
    _agrees(cross_check(lattice))


def test_the_written_script_runs_on_its_own(tmp_path):
    lattice = reference_lattice("hcp", 1000.0, per_side=3)
    script = write_opensees(tmp_path / "os", lattice, "HCP reference")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "self_weight: largest displacement" in done.stdout and "lateral: largest displacement" in done.stdout
    results = json.loads((script.parent / "results.json").read_text())
    ours = solve_truss(lattice)
    for case in ("self_weight", "lateral"):
        forces = np.array(results[case]["axial_forces"])
        assert np.abs(forces - ours[case]["axial_forces"]).max() < TOLERANCE * np.abs(forces).max()
        disp = np.linalg.norm(np.array(results[case]["displacements"]), axis=1).max()
        assert disp == pytest.approx(ours[case]["max_displacement_m"], rel=TOLERANCE)


def test_analyze_writes_the_script_and_reports_the_agreement(tmp_path):
    lattice = reference_lattice("fcc", 1000.0, per_side=3)
    path = tmp_path / "lattice.json"
    path.write_text(json.dumps({"positions": lattice.positions.tolist(), "edges": lattice.edges.tolist()}))
    done = subprocess.run([sys.executable, "-m", "warp_lattice.cli", "analyze", str(path), "--no-structure",
                           "--opensees", "os", "--out", "a.json"], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "os" / "model.py").is_file() and "relative difference" in done.stdout
    _agrees(json.loads((tmp_path / "a.json").read_text())["opensees"])
