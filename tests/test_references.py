"""Engineered references: FCC, HCP, SCP in a cube (thesis section 4, Appendix I.1)."""

import math

import numpy as np
import pytest

from warp_lattice.analysis.geometry import geometry_measurements
from warp_lattice.analysis.references import lattice_points, reference_lattice
from warp_lattice.errors import CapacityError, ParamError

H = math.sqrt(2.0 / 3.0)  # close-packed layer spacing / d
ROW = math.sqrt(3.0) / 2  # row spacing in a close-packed layer / d


def test_scp_three_per_side_is_the_27_node_grid():
    lat = reference_lattice("scp", 1000, per_side=3)
    g = geometry_measurements(lat)
    assert (lat.n_nodes, lat.n_edges) == (27, 54)
    assert 2 * lat.n_edges / lat.n_nodes == 4.0
    assert g["mean_length"] == 500.0 and g["mean_abs_deviation"] == 0.0 and g["mean_abs_deviation_pct"] == 0.0
    assert np.array_equal(np.unique(lat.positions), [-500.0, 0.0, 500.0])
    assert lat.envelope is not None and lat.envelope.volume == pytest.approx(1e9)


@pytest.mark.parametrize("p", [2, 3, 4, 5])
def test_scp_counts(p):
    lat = reference_lattice("scp", 10.0, per_side=p)
    assert (lat.n_nodes, lat.n_edges) == (p**3, 3 * p * p * (p - 1))
    assert lat.valence().max() == (6 if p > 2 else 3)


def test_appendix_i1_sphere_packing_threshold():
    """Spheres of diameter d in a cube of side n d: SCP holds n^3; FCC (close-packed layers) fewer below n = 6,
    231 > 216 at n = 6 (the thesis's numbers)."""
    def count(kind, n, layering=None):
        return reference_lattice(kind, float(n), per_side=n, fit="spheres", layering=layering, envelope=False).n_nodes

    for n in (2, 3, 4, 5):
        assert count("scp", n) == n**3
        assert count("fcc", n) < n**3
    assert count("scp", 6) == 216
    assert count("fcc", 6) == 231 == 7 * 33  # 7 layers of 33
    assert count("hcp", 6) == 231
    # the cubic orientations of the same FCC graph hold more: the thesis stacked close-packed layers
    assert count("fcc", 6, "square") == 244
    assert len(lattice_points("fcc", 5.0, 1.0, "cubic")) == 256


def _hex_points(box, d, stacking):
    """Close-packed layers by explicit rows (no lattice basis): A at the origin, B and C in the hollows."""
    shifts = {"A": (0.0, 0.0), "B": (d / 2, d * math.sqrt(3) / 6), "C": (d, d * math.sqrt(3) / 3)}
    pts = []
    eps = 1e-9 * box
    for k in range(int(math.floor(box / (H * d) + 1e-9)) + 1):
        sx, sy = shifts[stacking[k % len(stacking)]]
        for r in range(int(math.floor((box - sy) / (ROW * d) + 1e-9)) + 1):
            x0 = (sx + (r % 2) * d / 2) % d
            x = x0
            while x <= box + eps:
                pts.append((x, sy + r * ROW * d, k * H * d))
                x += d
    return np.array(pts)


def _brute_struts(pts, d):
    dist = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    return int(np.count_nonzero(np.triu(dist <= d * (1 + 1e-6), k=1)))


@pytest.mark.parametrize("kind,stacking", [("fcc", "ABC"), ("hcp", "AB")])
@pytest.mark.parametrize("p", [2, 3, 4, 5])
def test_close_packed_counts_by_explicit_rows(kind, stacking, p):
    side = 12.0
    lat = reference_lattice(kind, side, per_side=p)
    ref = _hex_points(side, side / (p - 1), stacking) - side / 2
    assert lat.n_nodes == len(ref)
    assert lat.n_edges == _brute_struts(ref, side / (p - 1))
    key = lambda a: a[np.lexsort(np.round(a, 6).T)]  # noqa: E731
    np.testing.assert_allclose(key(lat.positions), key(ref), atol=1e-9)


@pytest.mark.parametrize("p", [2, 3, 4, 5])
def test_fcc_square_layering_counts(p):
    """Square layers (p x p, then (p-1) x (p-1) offset), d / sqrt(2) apart, 4 + 4 struts between layers."""
    lat = reference_lattice("fcc", 1.0, per_side=p, layering="square")
    layers = int(math.floor((p - 1) * math.sqrt(2) + 1e-9)) + 1
    a, b = (layers + 1) // 2, layers // 2
    nodes = a * p * p + b * (p - 1) ** 2
    struts = a * 2 * p * (p - 1) + b * 2 * (p - 1) * (p - 2) + (layers - 1) * 4 * (p - 1) ** 2
    assert (lat.n_nodes, lat.n_edges) == (nodes, struts)


@pytest.mark.parametrize("kind", ["fcc", "hcp"])
def test_close_packed_interior_valence_is_twelve(kind):
    lat = reference_lattice(kind, 1000, per_side=6)
    val = lat.valence()
    assert val.max() == 12 and np.count_nonzero(val == 12) > 0
    np.testing.assert_allclose(lat.lengths(), 200.0, rtol=1e-12)
    assert np.all(np.abs(lat.positions) <= 500.0 + 1e-9)


def test_fcc_and_hcp_differ_in_stacking():
    """HCP has pairs at sqrt(8/3) d (a node above the next-but-one layer's node); FCC has none."""
    def has(kind):
        pts = reference_lattice(kind, 4.0, per_side=5).positions  # d = 1
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        return bool(np.any(np.abs(dist - math.sqrt(8 / 3)) < 1e-6))

    assert has("hcp") and not has("fcc")


@pytest.mark.parametrize("kind", ["scp", "fcc", "hcp"])
@pytest.mark.parametrize("target", [27, 64, 216])
def test_target_nodes_is_the_largest_that_fits(kind, target):
    lat = reference_lattice(kind, 1000, target_nodes=target)
    assert lat.n_nodes <= target
    d = lat.lengths()[0]
    counts = [len(lattice_points(kind, 1000.0, s)) for s in d * np.geomspace(0.6, 1.6, 400)]
    assert max(c for c in counts if c <= target) == lat.n_nodes  # no spacing does better
    assert len(lattice_points(kind, 1000.0, d * (1 + 1e-6))) < lat.n_nodes  # the largest spacing for the count
    assert np.isclose(lat.positions.max(), 500.0)  # touches a far face
    if kind == "scp" and round(target ** (1 / 3)) ** 3 == target:
        assert lat.n_nodes == target


def test_errors():
    with pytest.raises(ParamError, match="unknown reference"):
        reference_lattice("bcc", 1.0, per_side=3)
    with pytest.raises(ParamError, match="exactly one"):
        reference_lattice("scp", 1.0, per_side=3, target_nodes=27)
    with pytest.raises(ParamError, match="fcc only"):
        reference_lattice("scp", 1.0, per_side=3, layering="square")
    with pytest.raises(ParamError, match="at least 2"):
        reference_lattice("scp", 1.0, per_side=1)
    with pytest.raises(ParamError, match="positive"):
        reference_lattice("scp", -1.0, per_side=3)


@pytest.mark.parametrize("kind", ["scp", "fcc", "hcp"])
def test_too_large_a_reference_is_refused_before_it_is_built(kind, monkeypatch):
    """The estimate from the cell's density refuses what would not fit, and lets through what does."""
    from warp_lattice.analysis import references

    with pytest.raises(CapacityError, match=f"an {kind.upper()} reference of 100,000 nodes per side has about"):
        reference_lattice(kind, 1000.0, per_side=100_000)
    with pytest.raises(CapacityError, match="reference lattice of 1,000,000,000,000 nodes is over"):
        reference_lattice(kind, 1000.0, target_nodes=10**12)
    n4 = reference_lattice(kind, 1000.0, per_side=4).n_nodes
    monkeypatch.setattr(references, "MAX_REFERENCE_NODES", n4)
    assert reference_lattice(kind, 1000.0, per_side=4).n_nodes == n4  # the estimate is not above the count
    with pytest.raises(CapacityError, match="over the"):
        reference_lattice(kind, 1000.0, per_side=6)


@pytest.mark.parametrize("fit", ["span", "spheres"])
@pytest.mark.parametrize("kind,layering", [("scp", None), ("fcc", "close_packed"), ("fcc", "square"),
                                           ("fcc", "cubic"), ("hcp", None)])
def test_the_size_limit_never_refuses_a_lattice_that_fits(kind, layering, fit, monkeypatch):
    """With the limit set to a lattice's own count, that lattice is still built (the estimate is not above it)."""
    from warp_lattice.analysis import references

    for p in (2, 3, 4, 5, 7, 9, 12, 16):
        count = len(references._build(kind, 1000.0, references.neighbour_distance(kind, 1000.0, p, fit, layering),
                                      fit, layering))
        monkeypatch.setattr(references, "MAX_REFERENCE_NODES", count)
        assert reference_lattice(kind, 1000.0, per_side=p, fit=fit, layering=layering).n_nodes == count
