"""What ``run --view`` costs a run: the slowdown at 1,000 nodes, the hand-over per iteration at 100,000.

    python bench/view_overhead.py --json bench/results/view_overhead_cpu_2core.json [--device cpu]

1. A run of ``--nodes`` (1,000) nodes for ``--iterations`` iterations of the cube, timed three ways, interleaved
   ``--repeats`` times (the median is reported): ``plain`` (no view), ``view`` (the feed and the page's server, no
   browser), ``view+browser`` (headless Chromium, software WebGL, showing the page all the while: on a machine of
   few cores it competes with the run for them, so this is an upper bound). Also the process's CPU time (all its
   threads: the loop's hand-overs and the server's drawing; the browser is another process), steadier than the
   wall time on a shared machine, the updates the server sent a second, the loop's hand-overs as a share of the
   run's wall time (``hand-over``) and the drawing thread's CPU time as a share of it (``drawing``, mostly on
   another core).
2. ``--large`` (100,000) nodes: a whole run is too slow on a CPU, so a synthetic lattice is stepped: the nodes
   uniform in the cube at l0 = 1.1 L / N^(1/3) (as bench/step.py times iterations), ``--large-iterations`` times
   (each block without and with the view at least ``--large-seconds``: a block of 400 iterations on a GPU, 66 ms,
   measured only the first hand-over, which carries the struts);
   timed are one iteration, the loop's hand-over (the positions; the struts, which a run refreshes less often
   when dear), and the server's drawing of one frame (in its own thread, not in the loop). The share is the
   hand-over's cost per iteration were it made every iteration (the feed makes it far less often: within its budget).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def browser(url: str):
    """Headless Chromium showing ``url`` until killed (None without chromium): with a DevTools port it stays open and
    draws at the display's pace, as a user's browser does (software WebGL here)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        return None
    profile = tempfile.mkdtemp(prefix="view-bench-")
    return subprocess.Popen([exe, "--headless", "--no-sandbox", "--use-angle=swiftshader",
                             "--enable-unsafe-swiftshader", "--window-size=1000,700", "--remote-debugging-port=0",
                             f"--user-data-dir={profile}", url],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def timed_run(scene, device: str, mode: str) -> dict:
    from warp_lattice.engine.simulate import simulate

    if mode == "plain":
        t, c = time.perf_counter(), time.process_time()
        result = simulate(scene, device)
        return {"mode": mode, "s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
                "iterations": result.iterations}
    from warp_lattice.view.feed import LiveFeed
    from warp_lattice.view.live import LiveView

    feed = LiveFeed()
    live = LiveView(feed, port=free_port()).start()
    proc = None
    if mode == "view+browser":
        proc = browser(live.url)
        deadline = time.time() + 60
        while not live.view.server.get_clients() and time.time() < deadline:
            time.sleep(0.1)
    try:
        sent = live.view.sent
        t, c = time.perf_counter(), time.process_time()
        result = simulate(scene, device, [feed], watch=feed)
        s, cpu = time.perf_counter() - t, time.process_time() - c
        sent = live.view.sent - sent
        if proc is not None and (proc.poll() is not None or not live.view.server.get_clients()):
            raise RuntimeError("the browser left the page during the run")
    finally:
        if proc is not None:
            proc.kill()
            proc.wait()
        live.close()
    return {"mode": mode, "s": s, "cpu_s": cpu, "iterations": result.iterations, "handed_over": feed.handed,
            "handover_s": feed.spent, "handover_share_pct": 100 * feed.spent / s, "draw_cpu_s": live.draw_cpu_s,
            "draw_cpu_share_pct": 100 * live.draw_cpu_s / s, "updates_sent": sent, "updates_per_s": sent / s,
            "clients": 1 if proc is not None else 0}


def small(nodes: int, iterations: int, repeats: int, device: str, modes) -> list[dict]:
    from warp_lattice import load_scene

    scene = load_scene("cube").replace(simulation={"nodes": nodes, "max_iterations": iterations, "seed": 1})
    timed_run(scene, device, "plain")  # kernels compiled, caches warm
    rows = []
    for k in range(repeats):
        for mode in modes:
            row = {**timed_run(scene, device, mode), "repeat": k, "nodes": nodes}
            rows.append(row)
            print(f"  {mode:<13} {row['s']:7.2f} s  cpu {row['cpu_s']:7.2f} s  {row.get('updates_per_s', 0):5.1f} "
                  "updates/s", flush=True)
    return rows


def large(nodes: int, iterations: int, device: str, block_seconds: float = 20.0, repeats: int = 2) -> dict:
    """One iteration, the hand-over and the server's frame at ``nodes`` nodes: uniform in the cube at
    l0 = 1.1 L / N^(1/3), as bench/step.py times its iterations (about a settled lattice's valence)."""
    import importlib

    import warp as wp

    from warp_lattice import load_scene
    from warp_lattice.scene.validate import preflight
    from warp_lattice.view.frames import Frame
    from warp_lattice.view.server import LatticeView

    worlds = importlib.import_module("warp_lattice.engine.worlds")
    scene = load_scene("cube").replace(simulation={"nodes": nodes, "seed": 1})
    dev, envelope = preflight(scene, device)
    run = worlds.Worlds([scene], dev, [envelope])
    l0 = 1.1 * run.results[0].scale.spacing
    pad = run.presses[0].heights(run.controllers[0].pad)[0]
    steps, mean_valence, stats = [], 0.0, None
    for _ in range(iterations):
        t = time.perf_counter()
        stats = run.stepper.step(l0, pad, mean_valence, 0.0)
        steps.append(time.perf_counter() - t)
        mean_valence = 2.0 * stats.springs / nodes
    pos_t, springs_t = [], []
    for _ in range(3):
        t = time.perf_counter()
        x = run.state.positions32()
        pos_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        edges = run.stepper.springs_of_one()
        springs_t.append(time.perf_counter() - t)
    view = LatticeView(port=free_port())
    view.set_envelope(envelope)
    show_t, nodes_t = [], []
    for _ in range(3):
        t = time.perf_counter()
        view.show(Frame(x, edges, 1, 1, pad), ["bench"])
        show_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        view.show(Frame(x, edges, 1, 1, pad), ["bench"], struts=False)
        nodes_t.append(time.perf_counter() - t)
    shown = dict(view.shown)
    view.close()
    it_s = statistics.median(steps[1:] if len(steps) > 1 else steps)
    # blocks long enough for the feed's budget to act (a first hand-over carries the struts, as a run's does),
    # sized by a timed block that ends on the device (a step may return before its kernels are done)
    wp.synchronize_device(run.stepper.device)
    t = time.perf_counter()
    for _ in range(iterations):
        run.stepper.step(l0, pad, mean_valence, 0.0)
    wp.synchronize_device(run.stepper.device)
    per_iteration = (time.perf_counter() - t) / iterations
    blocks = _watched_blocks(run, l0, pad, mean_valence, max(iterations, math.ceil(block_seconds / per_iteration)),
                             repeats)
    pos_s, springs_s, show_s, nodes_s = (statistics.median(v) for v in (pos_t, springs_t, show_t, nodes_t))
    return {"nodes": nodes, "struts": int(len(edges)), "average_valence": 2.0 * len(edges) / nodes,
            "iteration_s": it_s, "iterations_s": steps, "positions_s": pos_s, "struts_s": springs_s,
            "handover_s": pos_s + springs_s, "server_frame_s": show_s,
            "server_nodes_frame_s": nodes_s,
            "handover_share_every_iteration": (pos_s + springs_s) / it_s,
            "positions_share_every_iteration": pos_s / it_s, "drawn": shown, **blocks}


def _watched_blocks(run, l0: float, pad: float, mean_valence: float, iterations: int, repeats: int = 2) -> dict:
    """Blocks of ``iterations`` iterations without and with the live view (feed and server, no browser),
    interleaved: the slowdown of the loop, and the updates the server sent."""
    import warp as wp

    from warp_lattice.view.feed import LiveFeed
    from warp_lattice.view.live import LiveView

    class Ctrl:  # what the panel reads of a controller
        compressions, phase = 0, type("P", (), {"value": "grow"})
        compression = type("C", (), {"count": 3})

    plain, watched, sent, struts_sent, refreshed = [], [], 0, 0, 0
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(iterations):
            run.stepper.step(l0, pad, mean_valence, 0.0)
        wp.synchronize_device(run.stepper.device)
        plain.append(time.perf_counter() - t)
        feed = LiveFeed()
        live = LiveView(feed, port=free_port()).start()
        feed._t0 = time.perf_counter()
        t = time.perf_counter()
        for it in range(iterations):
            stats = run.stepper.step(l0, pad, mean_valence, 0.0)
            if feed.due():
                feed.tick(it, Ctrl, stats, l0, pad, 0.0, run.state.positions32, run.stepper.springs_of_one)
        wp.synchronize_device(run.stepper.device)
        watched.append(time.perf_counter() - t)
        sent += live.view.sent
        struts_sent += live.view.struts_sent
        refreshed += feed.struts_handed
        live.close()
    seconds = sum(watched)
    return {"plain_block_s": plain, "watched_block_s": watched, "block_iterations": iterations,
            "block_slowdown_pct": 100 * (seconds / sum(plain) - 1), "block_updates_sent": sent,
            "block_updates_per_s": sent / seconds, "block_struts_drawn": struts_sent,
            "block_struts_drawn_per_s": struts_sent / seconds, "block_struts_refreshed": refreshed}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--iterations", type=int, default=8000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--large", type=int, default=100_000)
    ap.add_argument("--large-iterations", type=int, default=4)
    ap.add_argument("--large-seconds", type=float, default=20.0,
                    help="each block without / with the view lasts at least this long (more iterations if needed)")
    ap.add_argument("--large-repeats", type=int, default=2, help="interleaved block pairs at the large size")
    ap.add_argument("--no-browser", action="store_true")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    modes = ["plain", "view"] + ([] if args.no_browser or not shutil.which("chromium") else ["view+browser"])
    print(f"{args.nodes:,} nodes, {args.iterations:,} iterations, {args.device}:", flush=True)
    rows = small(args.nodes, args.iterations, args.repeats, args.device, modes)
    base = statistics.median(r["s"] for r in rows if r["mode"] == "plain")
    base_cpu = statistics.median(r["cpu_s"] for r in rows if r["mode"] == "plain")
    table = []
    for mode in modes:
        mine = [r for r in rows if r["mode"] == mode]
        s = statistics.median(r["s"] for r in mine)
        cpu = statistics.median(r["cpu_s"] for r in mine)
        ups = statistics.median(r.get("updates_per_s", 0.0) for r in mine)
        loop = statistics.median(r.get("handover_share_pct", 0.0) for r in mine)
        draw = statistics.median(r.get("draw_cpu_share_pct", 0.0) for r in mine)
        table.append({"mode": mode, "median_s": s, "slowdown_pct": 100 * (s / base - 1), "median_cpu_s": cpu,
                      "cpu_more_pct": 100 * (cpu / base_cpu - 1), "updates_per_s": ups,
                      "handover_share_pct": loop, "draw_cpu_share_pct": draw,
                      "runs_s": [round(r["s"], 3) for r in mine]})
    print(f"\n{'mode':<13} {'median s':>9} {'slowdown':>9} {'cpu s':>7} {'cpu more':>9} {'updates/s':>10} "
          f"{'hand-over':>10} {'drawing':>8}   runs")
    for t in table:
        print(f"{t['mode']:<13} {t['median_s']:9.2f} {t['slowdown_pct']:8.1f}% {t['median_cpu_s']:7.2f} "
              f"{t['cpu_more_pct']:8.1f}% {t['updates_per_s']:10.1f} {t['handover_share_pct']:9.1f}% "
              f"{t['draw_cpu_share_pct']:7.1f}%   {t['runs_s']}")
    big = None
    if args.large:
        print(f"\n{args.large:,} nodes (synthetic, {args.large_iterations} iterations):", flush=True)
        big = large(args.large, args.large_iterations, args.device, args.large_seconds, args.large_repeats)
        print(f"  iteration {big['iteration_s'] * 1e3:.0f} ms; hand-over: positions {big['positions_s'] * 1e3:.1f} ms "
              f"+ struts {big['struts_s'] * 1e3:.1f} ms ({big['struts']:,}) = "
              f"{100 * big['handover_share_every_iteration']:.1f}% of an iteration if handed over every one "
              f"(positions alone {100 * big['positions_share_every_iteration']:.1f}%); the server's frame "
              f"{big['server_frame_s'] * 1e3:.0f} ms, of its nodes alone {big['server_nodes_frame_s'] * 1e3:.1f} ms "
              "(its own thread)")
        print(f"  {big['block_iterations']} iterations without / with the view: {big['plain_block_s']} / "
              f"{big['watched_block_s']} s: {big['block_slowdown_pct']:.1f}% slower; {big['block_updates_sent']} "
              f"updates sent ({big['block_updates_per_s']:.1f} a second), the struts drawn {big['block_struts_drawn']} "
              f"times ({big['block_struts_drawn_per_s']:.2f} a second) from {big['block_struts_refreshed']} "
              "refreshes")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"device": args.device, "python": sys.version.split()[0], "small": {"rows": rows,
                       "table": table}, "large": big}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
