"""The view in a real browser: headless Chromium (software WebGL) loads the page, a screenshot shows the lattice.

Skipped where Chromium (Debian's ``chromium``; .ci/run installs it) or viser (the ``view`` extra) is absent.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("viser")
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium here (apt-get install chromium)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(url: str, path, tmp_path, wait_ms: int = 8000) -> np.ndarray:
    """The page after ``wait_ms`` of virtual time, as (H, W, 3) uint8 (each call in a profile of its own)."""
    import tempfile

    from matplotlib.image import imread

    profile = tempfile.mkdtemp(prefix="chromium-profile-", dir=tmp_path)

    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--hide-scrollbars", "--window-size=1000,700", f"--virtual-time-budget={wait_ms}",
           f"--user-data-dir={profile}", f"--screenshot={path}", url]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert path.is_file(), out.stderr[-2000:]
    return (imread(str(path))[..., :3] * 255).astype(np.uint8)


def screenshot_drawn(url: str, path, tmp_path, least: int, wait_ms: int = 8000, tries: int = 3) -> np.ndarray:
    """The page once it shows more than ``least`` lattice pixels: virtual time does not wait for the websocket
    that carries the scene, so on a loaded machine the first screenshot can come before the scene; each retry
    doubles the wait (a stalled Chromium counts as a try). The last image is returned either way, for the
    caller's assert to judge."""
    image = None
    for k in range(tries):
        try:
            image = screenshot(url, path, tmp_path, wait_ms=wait_ms << k)
        except subprocess.TimeoutExpired:  # headless Chromium can stall under virtual time: another try
            continue
        if lattice_pixels(image) > least:
            break
    assert image is not None, f"chromium took no screenshot of {url} in {tries} tries"
    return image


def lattice_pixels(image: np.ndarray) -> int:
    """Pixels of struts (green-dominant) or nodes (dark) in the middle of the page (away from the panel): the
    translucent envelope and the white background are neither."""
    h, w, _ = image.shape
    mid = image[int(0.2 * h):int(0.9 * h), int(0.25 * w):int(0.62 * w)].astype(int)
    r, g, b = mid[..., 0], mid[..., 1], mid[..., 2]
    green = (g > r + 25) & (g > b + 10)
    dark = (r < 90) & (g < 90) & (b < 90)
    return int((green | dark).sum())


def test_view_of_a_lattice_json_draws_it(tmp_path):
    from warp_lattice.analysis.references import reference_lattice
    from warp_lattice.record.export import write_lattice_json
    from warp_lattice.view.replay import FileView

    lattice = reference_lattice("scp", 1000.0, per_side=5)
    write_lattice_json(tmp_path / "scp.json", lattice)
    shown = FileView(tmp_path / "scp.json", port=free_port())
    try:
        assert shown.view.shown["nodes"] == lattice.n_nodes == 125 and shown.view.shown["struts"] == lattice.n_edges
        assert shown.view.node_cloud.points.shape == (125, 3)  # what it serves
        image = screenshot_drawn(shown.url, tmp_path / "json.png", tmp_path, least=300)
    finally:
        shown.close()
    assert lattice_pixels(image) > 300


def test_an_empty_page_is_told_from_a_drawn_one(tmp_path):
    """The pixel count is not fooled by the page itself: no lattice, no lattice pixels."""
    from warp_lattice.view.server import LatticeView

    view = LatticeView(port=free_port())
    try:
        image = screenshot(view.url, tmp_path / "empty.png", tmp_path, wait_ms=4000)
    finally:
        view.close()
    assert lattice_pixels(image) < 50


@pytest.fixture(scope="module")
def run_usd(tmp_path_factory):
    out = tmp_path_factory.mktemp("usd") / "cube.usda"
    done = subprocess.run([sys.executable, "-m", "warp_lattice.cli", "run", "cube", "--nodes", "40", "--seed", "1",
                           "--max-iterations", "4000", "--every", "500", "--out", str(out), "-q"],
                          capture_output=True, text=True, timeout=600)
    assert out.is_file(), done.stderr[-2000:]
    return out


def test_view_of_a_run_usd_has_a_slider_over_its_samples_and_the_states(run_usd, tmp_path):
    from warp_lattice.analysis.readers import read_usd
    from warp_lattice.view.replay import TIMELINE, FileView

    shown = FileView(run_usd, port=free_port())
    try:
        t = shown.timeline
        assert len(t.samples) == 8 and shown.slider.max == 7 and shown.view.shown["iteration"] == 4000
        shown.select(TIMELINE, 2)
        want = read_usd(run_usd, time=t.samples[2])
        assert shown.view.shown["iteration"] == want.iteration == 1500
        assert shown.view.shown["struts"] == want.lattice.n_edges and shown.view.shown["nodes"] == 40
        for state in t.states:
            shown.select(state, 0)
            assert shown.view.shown["struts"] == read_usd(run_usd, state=state).lattice.n_edges
        shown.select(TIMELINE, 7)
        image = screenshot_drawn(shown.url, tmp_path / "usd.png", tmp_path, least=100)
    finally:
        shown.close()
    assert lattice_pixels(image) > 100


def test_the_view_command_serves_until_ctrl_c(run_usd, tmp_path):
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "warp_lattice.cli", "view", str(run_usd), "--port", str(port)],
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert f"at http://127.0.0.1:{port}/" in line and "40 nodes" in line, line
        image = screenshot_drawn(f"http://127.0.0.1:{port}/", tmp_path / "cmd.png", tmp_path, least=100)
    finally:
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=60)[1]
    assert proc.returncode == 0, rest
    assert lattice_pixels(image) > 100


def test_a_live_run_in_the_browser_then_ctrl_c(tmp_path):
    """`run --view` (1,000 nodes: still growing when the page is taken): the page shows the lattice, the
    server's last frame had every node, and the interrupt leaves whole files and a report that says so."""
    port, report = free_port(), tmp_path / "run.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "warp_lattice.cli", "run", "cube", "--nodes", "1000", "--seed", "1",
                             "--view", "--port", str(port), "--report", str(report), "--out", str(tmp_path / "c.usda")],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.time() + 300
        line = ""
        while "view at" not in line and time.time() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "the run ended before its view started"
        assert f"view at http://127.0.0.1:{port}/" in line, line
        image = screenshot_drawn(f"http://127.0.0.1:{port}/", tmp_path / "live.png", tmp_path, least=100,
                                 wait_ms=10000)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert lattice_pixels(image) > 100
    summary = next(s for s in err.splitlines() if "view:" in s)
    assert "the last held 1,000 of 1,000 nodes" in summary, summary
    data = json.loads(report.read_text())
    assert data["interrupted"] is True and data["reliability"]["interrupted_by"] == "SIGINT"
    from warp_lattice.analysis.readers import read_usd

    assert read_usd(tmp_path / "c.usda").lattice.n_nodes == 1000  # the file is whole
