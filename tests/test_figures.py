"""PNG figures: written, valid, of a sensible size and not blank."""

import itertools

import numpy as np
import pytest
from matplotlib.image import imread
from scipy.spatial import cKDTree

from warp_lattice.figures import write_figures
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import primitive_envelope

PNG = b"\x89PNG\r\n\x1a\n"


def simple_cubic(n=3, side=1000.0):
    g = np.linspace(0.0, side, n)
    p = np.array(list(itertools.product(g, g, g)))
    return Lattice(p, np.array(sorted(cKDTree(p).query_pairs(side / (n - 1) * 1.001))))


def _check_png(path, min_px=300):
    data = path.read_bytes()
    assert data[:8] == PNG
    img = imread(path)
    h, w = img.shape[:2]
    assert h >= min_px and w >= min_px and max(h, w) <= 4000
    gray = img[..., :3].mean(axis=2)
    assert gray.var() > 1e-3  # not blank
    assert (gray < 0.5).mean() > 1e-3  # some dark ink (struts, nodes, text)
    return img


def test_scp_views_forces_and_histograms(tmp_path):
    lat = simple_cubic()
    forces = np.where(np.isclose(*lat.positions[lat.edges][:, :, 2].T), 0.0, -1.0)  # verticals compressed
    forces[0] = 0.5
    paths = write_figures(lat, tmp_path / "out", prefix="scp_", title="SCP 27", axial_forces=forces)
    assert [p.name for p in paths] == ["scp_views.png", "scp_forces.png", "scp_valence.png", "scp_lengths.png"]
    for p in paths:
        assert p.is_file() and p.parent == tmp_path / "out"
        _check_png(p)
    views = _check_png(paths[0], min_px=800)
    # the struts are drawn near-mean green in the length-deviation views
    rgb = views[..., :3]
    green = (rgb[..., 1] > 0.6) & (rgb[..., 0] < 0.3) & (rgb[..., 2] < 0.4)
    assert green.mean() > 1e-3
    forces_img = _check_png(paths[1], min_px=800)[..., :3]
    blue = (forces_img[..., 2] > 0.7) & (forces_img[..., 0] < 0.3)
    red = (forces_img[..., 0] > 0.7) & (forces_img[..., 1] < 0.3) & (forces_img[..., 2] < 0.3)
    assert blue.mean() > 1e-3 and red.mean() > 1e-5


def test_random_lattice_with_envelope_and_no_forces(tmp_path):
    rng = np.random.default_rng(5)
    p = rng.random((120, 3)) * 900.0 - 450.0
    lat = Lattice(p, np.array(sorted(cKDTree(p).query_pairs(230.0))), primitive_envelope("box", 1000.0))
    paths = write_figures(lat, tmp_path)
    assert [x.name for x in paths] == ["views.png", "valence.png", "lengths.png"]
    for x in paths:
        _check_png(x)


def test_degenerate_lattices_and_bad_forces(tmp_path):
    lat = Lattice([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]], np.zeros((0, 2)))
    for x in write_figures(lat, tmp_path, prefix="bare_"):
        assert x.read_bytes()[:8] == PNG
    with pytest.raises(ValueError, match="struts"):
        write_figures(simple_cubic(), tmp_path, axial_forces=np.zeros(3))
