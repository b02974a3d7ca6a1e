"""The browser view: what is drawn (budgets, colours), the run's feed (pace, pause, stop), the CLI's lines."""

import os
import signal
import threading
import time

import numpy as np
import pytest
from run_helpers import cube, same_result

from warp_lattice import cli
from warp_lattice.engine.simulate import simulate
from warp_lattice.record.usd import deviation_colors
from warp_lattice.view.feed import LiveFeed
from warp_lattice.view.frames import Frame, Normaliser, draw_arrays, inset_vertices, strut_subset


def _lattice(n, seed=0, per_node=6):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 1000, (n, 3))
    i = rng.integers(0, n, n * per_node)
    j = rng.integers(0, n, n * per_node)
    edges = np.unique(np.sort(np.stack([i, j], 1)[i != j], axis=1), axis=0)
    return pos, edges


def test_draw_arrays_within_budget_draw_everything_in_the_repository_colours():
    pos, edges = _lattice(300)
    arrays = draw_arrays(Frame(pos, edges), Normaliser.of_box([0, 0, 0], [1000, 1000, 1000]))
    assert arrays.points.shape == (300, 3) and arrays.segments.shape == (len(edges), 2, 3)
    assert not arrays.subset and "subset" not in arrays.caption()
    assert np.abs(arrays.points).max() <= 0.5 + 1e-6  # the box's diagonal is 1: half of it from the centre
    lengths = np.linalg.norm(pos[edges[:, 0]] - pos[edges[:, 1]], axis=1)
    want = deviation_colors(lengths) * 255
    assert np.abs(arrays.colors[:, 0] - want).max() <= 2 and np.array_equal(arrays.colors[:, 0], arrays.colors[:, 1])
    assert len(np.unique(arrays.colors[:, 0], axis=0)) > 20  # a range of colours, not one


def test_beyond_the_budget_a_stable_subset_is_drawn_and_said():
    pos, edges = _lattice(2000)
    arrays = draw_arrays(Frame(pos, edges), Normaliser.of_box([0, 0, 0], [1000] * 3), node_budget=500,
                         strut_budget=1000)
    assert len(arrays.points) == 500 and 0 < len(arrays.segments) <= 1000
    assert arrays.subset and arrays.caption().startswith("subset drawn: 500 of 2,000 nodes")
    again = strut_subset(edges[::-1].copy(), 1000)  # the same pairs, whatever their order
    assert {tuple(e) for e in again} == {tuple(e) for e in strut_subset(edges, 1000)}


def test_inset_vertices_move_inwards_by_the_inset():
    from warp_lattice import load_scene

    env = load_scene("cube").envelope
    moved = inset_vertices(env.vertices, env.faces, 100.0)
    assert np.allclose(np.linalg.norm(moved - env.vertices, axis=1), 100.0)
    lo, hi = env.bounds
    assert (moved > lo).all() and (moved < hi).all()


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class _Ctrl:
    compressions = 0

    class compression:  # noqa: N801 (the controller's attribute)
        count = 3

    class phase:  # noqa: N801
        value = "grow"


class _Stats:
    min_valence, max_valence, max_speed = 2, 9, 0.5


def test_the_feed_keeps_its_pace_and_its_budget():
    clock = _Clock()
    feed = LiveFeed(rate=10.0, budget=0.05, clock=clock, stop_signal=False)
    feed._t0 = 0.0
    springs_calls = []

    def springs():  # struts that cost 20 ms each
        springs_calls.append(clock.t)
        clock.t += 0.02
        return np.zeros((0, 2), np.int32)

    handed = 0
    for _ in range(20000):  # 20 s of 1 ms iterations
        clock.t += 0.001
        if feed.due():
            feed.tick(1, _Ctrl, _Stats, 1.0, 0.0, 0.0, lambda: np.zeros((1, 3)), springs)
            handed += 1
    run_time = clock.t - feed.spent
    assert feed.handed == handed and feed.sequence == handed
    assert 5 * clock.t <= handed <= 10 * clock.t + 1  # at least 5 a second, never more than the rate
    assert feed.spent <= 0.06 * run_time  # the budget (and one hand-over over it at most)
    assert len(springs_calls) < handed  # the dear struts less often than the positions


def test_the_reader_takes_the_newest_frame_and_never_blocks_the_writer():
    feed = LiveFeed(stop_signal=False)
    for k in range(5):
        feed._put(Frame(np.zeros((k + 1, 3)), np.zeros((0, 2)), iteration=k))
    seq, frame = feed.take(0, timeout=0.1)
    assert seq == 5 and frame.iteration == 4  # the four before were never queued
    assert feed.take(seq, timeout=0.05) == (seq, None)


def test_a_watched_run_is_the_same_run():
    scene = cube(30, iterations=3000)
    feed = LiveFeed(rate=1000.0, budget=1.0, stop_signal=False)
    watched = simulate(scene, "cpu", [feed], watch=feed)
    plain = simulate(scene, "cpu")
    same_result(watched, plain)
    assert feed.handed > 10 and feed.finished.is_set()
    _, last = feed.take(0, timeout=0.1)
    assert last.iteration == watched.iterations and np.array_equal(last.positions, watched.final.lattice.positions)


def _control(feed, action, result):
    """In a thread: wait for the run's first frames, then ``action(feed)``; ``result`` gets what it saw."""
    def go():
        deadline = time.time() + 120
        while feed.handed < 3 and time.time() < deadline:
            time.sleep(0.01)
        action(feed, result)

    t = threading.Thread(target=go, daemon=True)
    t.start()
    return t


def test_pause_holds_the_loop_and_ctrl_c_still_stops_it():
    feed = LiveFeed(rate=100.0, budget=1.0, stop_signal=False)
    seen = {}

    def pause_then_signal(feed, seen):
        feed.pause()
        time.sleep(0.3)
        seen["at_pause"] = feed.take(0, 0.1)[1].iteration
        handed = feed.handed
        time.sleep(1.0)
        seen["later"] = feed.take(0, 0.1)[1].iteration
        seen["handed"] = feed.handed - handed
        os.kill(os.getpid(), signal.SIGINT)

    thread = _control(feed, pause_then_signal, seen)
    result = simulate(cube(30, iterations=10**6), "cpu", [feed], watch=feed)
    thread.join(5)
    assert seen["later"] == seen["at_pause"] and seen["handed"] == 0  # held: no iteration, no hand-over
    assert result.interrupted and result.interrupted_by == "SIGINT" and result.iterations == seen["at_pause"]


def test_stop_is_the_clean_interrupt_of_ctrl_c():
    feed = LiveFeed(rate=100.0, budget=1.0)
    thread = _control(feed, lambda feed, seen: seen.update(first=feed.stop(), second=feed.stop()), seen := {})
    result = simulate(cube(30, iterations=10**6), "cpu", [feed], watch=feed)
    thread.join(5)
    assert seen == {"first": True, "second": False}  # a second press does not tear the iteration
    assert result.interrupted and result.interrupted_by == "SIGINT" and result.final is not None


def test_view_without_viser_is_one_line(monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "viser" else real(name, *a))
    assert cli.main(["run", "cube", "--nodes", "8", "--view"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["warp-lattice: error: --view needs viser, not installed here: pip install -e '.[view]'"]
    assert cli.main(["view", "x.json"]) == cli.EXIT_BAD_INPUT
    assert "view needs viser" in capsys.readouterr().err


def test_port_without_view_and_a_port_in_use_are_one_line(capsys):
    import socket

    assert cli.main(["run", "cube", "--nodes", "8", "--port", "9000"]) == cli.EXIT_BAD_INPUT
    assert "--port is the page of --view" in capsys.readouterr().err
    pytest.importorskip("viser")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert cli.main(["run", "cube", "--nodes", "8", "--view", "--port", str(port)]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--port {port}: cannot serve on 127.0.0.1:{port}" in err[0]


def test_view_of_an_export_folder_and_of_a_missing_file(tmp_path, capsys):
    pytest.importorskip("viser")
    from warp_lattice.lattice import Lattice
    from warp_lattice.record.export import export_all
    from warp_lattice.view.replay import FileView

    pos, edges = _lattice(50)
    export_all(tmp_path / "out", Lattice(pos, edges))
    shown = FileView(tmp_path / "out", port=None)
    try:
        assert shown.view.shown == {"nodes": 50, "struts": len(edges), "nodes_total": 50, "struts_total": len(edges),
                                    "iteration": None, "struts_iteration": None}
        assert shown.view.node_cloud.points.shape == (50, 3)
    finally:
        shown.close()
    assert cli.main(["view", str(tmp_path / "nothing.json")]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def test_dear_struts_space_their_own_refreshes_not_the_positions_updates():
    """100,000 nodes on a GPU: an iteration 0.12 ms, the positions 2.2 ms, the struts 118 ms (bench/view_overhead.py
    on an H200): the positions still go at least 5 times a second, the struts come every few seconds, and the whole
    keeps within the budget."""
    clock = _Clock()
    feed = LiveFeed(rate=10.0, budget=0.04, clock=clock, stop_signal=False)
    feed._t0 = 0.0
    struts_at = []

    def positions():
        clock.t += 0.0022
        return np.zeros((1, 3))

    def springs():
        struts_at.append(clock.t)
        clock.t += 0.118
        return np.zeros((0, 2), np.int32)

    while clock.t < 60.0:  # a minute of the run
        clock.t += 0.00012
        if feed.due():
            feed.tick(1, _Ctrl, _Stats, 1.0, 0.0, 0.0, positions, springs)
    assert feed.handed >= 5 * clock.t
    assert feed.spent <= 0.04 * (clock.t - feed.spent) + 0.118 + 0.0022
    gaps = np.diff(struts_at)
    assert len(struts_at) >= 8 and np.median(gaps) < 8.0 and gaps.max() < 15.0  # every few seconds (the first
    # waits longest: the positions take half the budget from the start, and the first struts' cost is repaid first)
    assert abs(feed.spent_positions + 0.118 * len(struts_at) - feed.spent) < 1e-6


def _work(seconds):
    """Spend ``seconds`` of this thread's CPU time (the view's duty counts CPU time, not waits)."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


class _TimedView:
    """A view whose draws cost what 100,000 nodes cost on a GPU host (the nodes 3 ms, the struts 33 ms more)."""

    def __init__(self):
        self.shown = {"struts_iteration": None}
        self.draws, self.strut_draws, self.busy = [], [], 0.0

    def show(self, frame, lines, struts=True):
        start = time.thread_time()
        _work(0.003)
        if struts:
            _work(0.033)
            self.strut_draws.append(time.perf_counter())
            self.shown["struts_iteration"] = frame.edges_iteration
        self.draws.append(time.perf_counter())
        self.busy += time.thread_time() - start
        return time.thread_time() - start - 0.003 if struts else 0.0

    def close(self):
        pass


def test_the_view_draws_the_nodes_at_the_feeds_rate_and_spaces_dear_struts():
    from warp_lattice.view import live

    feed = LiveFeed(stop_signal=False)
    view = live.LiveView(feed, port=None)
    view.view.close()
    view.view = _TimedView()
    view.start()
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < 3.0:  # a run handing a frame over every 50 ms (the feed's rate is 10 a second)
        k += 1
        feed._put(Frame(np.zeros((4, 3)), np.zeros((0, 2), np.int32), k, k - k % 20, info={"iteration": k}))
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    view._closing.set()
    view._thread.join(timeout=5)
    drawn = view.view
    assert len(drawn.draws) >= 5 * wall  # the nodes: at least 5 updates a second, near every frame handed over
    assert 2 <= len(drawn.strut_draws) <= wall / (0.033 / (live.STRUT_SHARE * live.DUTY)) + 2  # ~ every 0.8 s
    assert drawn.busy <= live.DUTY * wall + 0.04  # the whole within the duty, in CPU time (one draw of slack)
