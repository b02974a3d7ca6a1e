"""Population statistics: valence PCA and the measurement correlation matrix; the analysis summary."""

import json

import numpy as np
import pytest

from warp_lattice.analysis.population import (
    THESIS_KEYS,
    correlation_matrix,
    flatten_scalars,
    measurement_rows,
    valence_matrix,
    valence_pca,
)
from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.summary import analyze_lattice, jsonable, summary_table_rows


def test_valence_matrix_pads_and_normalises():
    x = valence_matrix([[0, 2, 2], [1, 0, 0, 3], [0, 0]])
    np.testing.assert_allclose(x, [[0, 0.5, 0.5, 0], [0.25, 0, 0, 0.75], [0, 0, 0, 0]])
    np.testing.assert_allclose(valence_matrix([[0, 2, 2]], normalise=False), [[0, 2, 2]])


def test_pca_of_a_one_parameter_family():
    p = np.array([0, 0, 0, 0.5, 0.5, 0, 0])
    q = np.array([0, 0, 0, 0, 0, 0.5, 0.5])
    t = np.linspace(0, 1, 9)
    rows = [100 * (w * p + (1 - w) * q) for w in t]  # counts; normalised by the PCA
    pca = valence_pca(rows)
    assert pca["explained_variance_ratio"][0] == pytest.approx(1.0)
    assert np.all(pca["explained_variance_ratio"][1:] < 1e-20)
    direction = (p - q) / np.linalg.norm(p - q)
    assert abs(pca["components"][0] @ direction) == pytest.approx(1.0)
    score = pca["scores"][:, 0]
    np.testing.assert_allclose(np.abs(np.diff(score)), np.abs(np.diff(score))[0])  # linear in t
    np.testing.assert_allclose(pca["mean"], 0.5 * (p + q))
    assert list(pca["valences"]) == list(range(7))


def test_pca_of_two_independent_directions():
    rng = np.random.default_rng(0)
    base = np.array([0, 0, 0.2, 0.2, 0.2, 0.2, 0.2])
    v1 = np.array([0, 0, 1, -1, 0, 0, 0]) * 0.1
    v2 = np.array([0, 0, 0, 0, 1, -1, 0]) * 0.02
    a, b = rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200)
    a, b = a - a.mean(), b - b.mean()
    b -= a * (a @ b) / (a @ a)  # uncorrelated scores: the components are exactly v1, v2
    rows = base + a[:, None] * v1 + b[:, None] * v2
    pca = valence_pca(rows, n_components=2)
    assert pca["components"].shape == (2, 7) and pca["scores"].shape == (200, 2)
    assert pca["explained_variance_ratio"].sum() == pytest.approx(1.0)
    ratio = (a @ a * 0.02) / (a @ a * 0.02 + b @ b * 0.0008)
    assert pca["explained_variance_ratio"][0] == pytest.approx(ratio)
    assert abs(pca["components"][0] @ v1 / np.linalg.norm(v1)) == pytest.approx(1.0)
    assert abs(pca["components"][1] @ v2 / np.linalg.norm(v2)) == pytest.approx(1.0)
    # scores reconstruct the centred rows
    np.testing.assert_allclose(pca["scores"] @ pca["components"] + pca["mean"], rows, atol=1e-12)


def test_correlation_matrix():
    rng = np.random.default_rng(1)
    x = rng.normal(size=50)
    y = rng.normal(size=50)
    rows = [{"x": a, "twice": 2 * a + 1, "neg": -a, "y": b, "const": 3.0} for a, b in zip(x, y, strict=True)]
    c = correlation_matrix(rows)
    assert c["names"] == ["x", "twice", "neg", "y", "const"]
    m = c["matrix"]
    assert m[0, 1] == pytest.approx(1.0) and m[0, 2] == pytest.approx(-1.0)
    assert m[0, 3] == pytest.approx(np.corrcoef(x, y)[0, 1])
    assert np.all(np.isnan(m[4])) and np.all(np.isnan(m[:, 4]))
    np.testing.assert_allclose(m, m.T, equal_nan=True)
    assert np.all(c["pairs"][:4, :4] == 50)


def test_correlation_is_pairwise_complete():
    x = np.arange(10.0)
    y = x**2
    y_missing = y.copy()
    y_missing[[2, 5]] = np.nan
    z = np.where(x < 3, np.nan, -x)
    c = correlation_matrix(np.column_stack([x, y_missing, z]), names=["x", "y", "z"])
    keep = ~np.isnan(y_missing)
    assert c["matrix"][0, 1] == pytest.approx(np.corrcoef(x[keep], y[keep])[0, 1])
    assert c["matrix"][0, 2] == pytest.approx(-1.0)
    assert c["pairs"][0, 1] == 8 and c["pairs"][0, 2] == 7 and c["pairs"][1, 2] == 6
    few = correlation_matrix([{"a": 1, "b": 2}, {"a": 2, "b": None}], min_pairs=3)
    assert np.all(np.isnan(few["matrix"]))


def test_flatten_scalars():
    flat = flatten_scalars({"a": {"b": 1, "c": [1, 2], "d": None, "e": True, "f": "x"}, "g": 2.5})
    assert set(flat) == {"a.b", "a.d", "g"} and np.isnan(flat["a.d"])


@pytest.fixture(scope="module")
def analyses():
    lats = [reference_lattice(k, 1000, target_nodes=n) for k in ("scp", "fcc", "hcp") for n in (27, 64, 125)]
    return [analyze_lattice(lat, structure=False, truss=False, samples=2000) for lat in lats]


def test_analysis_is_json_ready(analyses):
    a = analyses[0]
    json.dumps(a, allow_nan=False)
    assert set(a) == {"meta", "geometry", "topology", "rigidity", "considerations", "fill", "structure_dynamic",
                      "truss"}
    assert a["structure_dynamic"] == {"skipped": "disabled"} and a["truss"] == {"skipped": "disabled"}
    assert a["geometry"]["nodes"] == 27 and a["topology"]["average_valence"] == 4.0
    assert a["rigidity"]["mechanisms"] == 3 * 27 - 6 - 54
    labels = [label for label, _ in summary_table_rows(a)]
    assert "rigidity" in labels and "valence histogram" in labels
    assert jsonable({"x": np.float32(np.nan), "y": np.arange(2)}) == {"x": None, "y": [0, 1]}


def test_population_of_references(analyses):
    names, rows = measurement_rows(analyses)
    assert names == list(THESIS_KEYS)
    c = correlation_matrix(rows, names)
    k = names.index("geometry.nodes"), names.index("geometry.springs")
    assert c["matrix"][k] > 0.9  # struts grow with nodes
    pca = valence_pca([a["topology"]["valence_histogram"] for a in analyses])
    assert pca["components"].shape[1] == 13  # valences 0..12


def test_the_structural_tests_iterations_reach_the_references():
    """``reference_rows(structure_iterations=...)`` runs the test that long (the iterations ablation): no second
    ``iterations`` keyword, and a test of 5 iterations has not yet moved the lattice as far as one of 1000."""
    from warp_lattice.experiment.engineered import reference_rows

    short, default = (reference_rows(1000.0, [27], structure_iterations=k) for k in (5, None))
    assert [r["kind"] for r in short] == [r["kind"] for r in default]
    for s, d in zip(short, default, strict=True):
        assert s["displacement"] < d["displacement"]


def test_the_reference_sizes_rule():
    """"counts" (the default) adds, for every node count, the largest lattice of at most N nodes to the whole ones;
    "whole" keeps the whole lattices only (the reference-size ablation); another word is one clear error."""
    from warp_lattice.errors import ParamError
    from warp_lattice.experiment.engineered import reference_lattices

    counts = [8, 27, 40, 64, 100]
    every, whole = (reference_lattices(1000.0, counts, sizes=s) for s in ("counts", "whole"))
    for kind in ("fcc", "hcp"):  # in the 1000-cube: FCC 4, 18, 53 whole, and 8, 23, 36, 56, 96 sized to counts
        assert set(whole[kind]) < set(every[kind]) and max(every[kind]) <= 100
    assert sorted(whole["fcc"]) == [4, 18, 53] and {8, 23, 36, 56, 96} <= set(every["fcc"])
    assert sorted(whole["scp"]) == sorted(every["scp"]) == [8, 27, 64]  # SCP's sized ones are its whole cubes
    with pytest.raises(ParamError, match="reference sizes 'nearest'"):
        reference_lattices(1000.0, counts, sizes="nearest")
