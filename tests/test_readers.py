"""Reading lattices back: CSV pair, lattice JSON, and the generator's USD."""

import json

import numpy as np
import pytest
import trimesh

from warp_lattice import load_scene, simulate
from warp_lattice.analysis.readers import LatticeReadError, load_lattice, read_lattice
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.summary import analyze_lattice
from warp_lattice.errors import LatticeError
from warp_lattice.record.export import write_csv, write_lattice_json
from warp_lattice.record.usd import UsdRecorder


@pytest.fixture(scope="module")
def lattice():
    lat = reference_lattice("hcp", 1000, target_nodes=40)
    jitter = np.random.default_rng(0).normal(0, 3, lat.positions.shape)
    return type(lat)(lat.positions + jitter, lat.edges)


@pytest.fixture(scope="module")
def usd_run(tmp_path_factory):
    """One generator run of 8 nodes in the cube, recorded to USD (about 8 s on CPU)."""
    path = tmp_path_factory.mktemp("usd") / "cube8.usda"
    result = simulate(load_scene("cube").replace(simulation={"nodes": 8}), "cpu", recorders=[UsdRecorder(path)])
    return path, result


def test_csv_round_trip(tmp_path, lattice):
    nodes_csv, edges_csv = write_csv(tmp_path, lattice)
    for path in (tmp_path, nodes_csv, edges_csv):
        got = load_lattice(path)
        assert got.format == "csv"
        np.testing.assert_allclose(got.lattice.positions, lattice.positions, rtol=1e-8)
        assert np.array_equal(got.lattice.edges, lattice.edges)


def test_json_round_trip(tmp_path, lattice):
    write_lattice_json(tmp_path / "lattice.json", lattice)
    got = read_lattice(tmp_path / "lattice.json")
    np.testing.assert_array_equal(got.positions, lattice.positions)
    np.testing.assert_array_equal(got.edges, lattice.edges)
    assert got.envelope is None


def test_json_with_envelope_and_canonical_edges(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(2, 2, 2)).export(tmp_path / "meshes" / "box.stl")
    data = {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "edges": [[1, 0], [0, 2], [0, 1]],
            "envelope": "meshes/box.stl", "l0": 1.5}
    (tmp_path / "lat.json").write_text(json.dumps(data))
    got = load_lattice(tmp_path / "lat.json")
    assert got.lattice.edges.tolist() == [[0, 1], [0, 2]]
    assert got.lattice.envelope.volume == pytest.approx(8.0) and got.l0 == 1.5


def test_usd_states_and_time_samples(usd_run):
    path, result = usd_run
    for name in ("before_compression", "after_compression"):
        got = load_lattice(path, state=name)
        snap = result.states[name]
        assert got.format == "usd" and got.state == name and set(got.states) == {*result.states, "braced"}
        np.testing.assert_allclose(got.lattice.positions, snap.lattice.positions, atol=1e-3)  # float32 in USD
        assert np.array_equal(got.lattice.edges, snap.lattice.edges)
        assert got.iteration == snap.iteration and got.l0 == pytest.approx(snap.l0)
        assert got.lattice.n_edges == 12 and np.all(got.lattice.valence() == 3)
        assert got.lattice.envelope.volume == pytest.approx(1e9, rel=1e-6)
    braced = load_lattice(path, state="braced")  # the cube's 12 edges and 6 braces: the frame the run ends with
    assert np.array_equal(braced.lattice.edges, result.braced.lattice.edges) and braced.lattice.n_edges == 12 + 6
    assert result.bracing["mechanisms_before"] == 6 and result.bracing["rigid"]
    last = load_lattice(path)  # default: the last time sample
    assert last.iteration == result.final.iteration and last.time is not None
    assert np.array_equal(last.lattice.edges, result.final.lattice.edges)
    first = load_lattice(path, time=0.5)  # the sample at or before 0.5
    assert first.time == 0.0 and first.iteration == result.log[0]["iteration"]
    assert first.lattice.n_edges == result.log[0]["springs"]


def test_usd_to_analysis(usd_run):
    a = analyze_lattice(read_lattice(usd_run[0], state="after_compression"), structure=False, truss=False,
                        samples=2000)
    assert a["rigidity"]["mechanisms"] == 6 and a["considerations"]["conformance"]["available"]
    assert a["geometry"]["mean_length"] == pytest.approx(1000, rel=0.01)


def test_usd_errors(usd_run):
    path = usd_run[0]
    with pytest.raises(LatticeReadError, match="no state 'middle' .*before_compression, after_compression"):
        load_lattice(path, state="middle")
    with pytest.raises(LatticeReadError, match="before the first sample"):
        load_lattice(path, time=-1)
    with pytest.raises(LatticeReadError, match=r"time nan is not a number \(the samples run 0 to"):
        load_lattice(path, time=float("nan"))
    with pytest.raises(LatticeReadError, match="not both"):
        load_lattice(path, state="after_compression", time=3)


def test_errors(tmp_path):
    with pytest.raises(LatticeReadError, match="does not exist"):
        load_lattice(tmp_path / "missing.usda")
    bad = tmp_path / "bad.json"
    bad.write_text('{"positions": [[0, 0, 0]], "edges": [}')
    with pytest.raises(LatticeReadError, match="not valid JSON.*line 1"):
        load_lattice(bad)
    bad.write_text('{"positions": [[0, 0, 0], [1, 0, 0]], "edges": [[0, 2]]}')
    with pytest.raises(LatticeReadError, match=r"edge 0 \(0, 2\) is out of range for 2 nodes"):
        load_lattice(bad)
    bad.write_text('{"positions": [[0, 0, 0], [1, 0, 0]], "edges": [[1, 1]]}')
    with pytest.raises(LatticeReadError, match="to itself"):
        load_lattice(bad)
    bad.write_text('{"positions": [[0, 0], [1, 0]], "edges": []}')
    with pytest.raises(LatticeReadError, match="N x 3"):
        load_lattice(bad)
    bad.write_text('{"nodes": []}')
    with pytest.raises(LatticeReadError, match="positions"):
        load_lattice(bad)
    (tmp_path / "nodes.csv").write_text("id,x,y,z,valence\n0,0,0,0,0\n")
    with pytest.raises(LatticeReadError, match="edges.csv"):
        load_lattice(tmp_path / "nodes.csv")
    with pytest.raises(LatticeReadError, match="USD files only"):
        load_lattice(tmp_path / "nodes.csv", state="after_compression")
    (tmp_path / "garbage.usda").write_text("not usd")
    with pytest.raises(LatticeReadError, match="cannot be opened as USD"):
        load_lattice(tmp_path / "garbage.usda")
    (tmp_path / "x.obj").write_text("")
    with pytest.raises(LatticeReadError, match="unknown lattice format"):
        load_lattice(tmp_path / "x.obj")
    assert issubclass(LatticeReadError, LatticeError)


def test_empty_csv_pair(tmp_path):
    (tmp_path / "nodes.csv").write_text("id,x,y,z,valence\n0,0,0,0,0\n1,1,0,0,0\n")
    (tmp_path / "edges.csv").write_text("i,j,length\n")
    lat = read_lattice(tmp_path)
    assert lat.n_nodes == 2 and lat.n_edges == 0
