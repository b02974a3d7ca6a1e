"""The README's picture of the live view: a run with --view, headless Chromium's screenshot during a compression.

    PYTHONPATH=. python bench/view_screenshot.py --out docs/view.png [--nodes 200] [--phase "pad down"]

The run is the CLI's (``simulate`` with the view's feed); once the panel's phase contains ``--phase`` and the
pad has travelled ``--travel`` of the way, the run is paused (the loop held, as the Pause button does), the page
is taken, and the run is stopped (as the Stop button does).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/view.png")
    ap.add_argument("--nodes", type=int, default=200)
    ap.add_argument("--phase", default="pad down")
    ap.add_argument("--travel", type=float, default=40.0, help="percent of the pad's way down")
    ap.add_argument("--size", default="1100,720")
    args = ap.parse_args(argv)
    from warp_lattice import load_scene
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.view.feed import LiveFeed
    from warp_lattice.view.live import LiveView

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        print("no chromium here", file=sys.stderr)
        return 2
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    scene = load_scene("cube").replace(simulation={"nodes": args.nodes, "seed": 1})
    feed = LiveFeed()
    live = LiveView(feed, port=port, title=f"warp-lattice: cube, {args.nodes} nodes").start()

    def shoot():
        seen = 0
        while True:
            seen, frame = feed.take(seen, timeout=1.0)
            phase = frame.info.get("phase", "") if frame is not None else ""
            if args.phase in phase and phase.rstrip("%").split()[-1].isdigit() \
                    and float(phase.rstrip("%").split()[-1]) >= args.travel:
                break
            if feed.finished.is_set():
                return
        feed.pause()
        time.sleep(1.0)
        with tempfile.TemporaryDirectory() as profile:
            subprocess.run([exe, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                            "--hide-scrollbars", f"--window-size={args.size}", "--virtual-time-budget=10000",
                            f"--user-data-dir={profile}", f"--screenshot={args.out}", live.url],
                           capture_output=True, timeout=300)
        print(f"{args.out}: {phase}", file=sys.stderr)
        feed.stop()

    threading.Thread(target=shoot, daemon=True).start()
    result = simulate(scene, "cpu", [feed], watch=feed)
    live.close()
    print(f"stopped at iteration {result.iterations} ({result.interrupted_by or 'not interrupted'})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
