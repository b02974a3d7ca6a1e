"""``warp-lattice view`` and ``run --view``: the browser page of a lattice."""

from __future__ import annotations

import sys

from warp_lattice.cli.common import _require


def _close_view(args) -> None:
    live = getattr(args, "live", None)
    if live is not None:
        args.live = None
        live.close()
        print(f"warp-lattice: {live.summary()}", file=sys.stderr)


def _start_view(args, scene):
    """The live view's feed and page (before the kernels compile: the page shows the run from its start)."""
    from warp_lattice.view.feed import LiveFeed
    from warp_lattice.view.live import LiveView

    feed = LiveFeed()
    title = f"warp-lattice: {scene.name}, {scene.params.simulation.nodes:,} nodes"
    args.live = LiveView(feed, args.host, args.port, title=title).start()
    print(f"warp-lattice: view at {args.live.url} (pause, resume and stop in its panel)", file=sys.stderr, flush=True)
    return feed


def _view(args) -> int:
    """``view FILE``: serve the file's lattice until Ctrl-C (then exit 0: closing the page is how a view ends)."""
    _require("view", ("viser",), "view")
    from warp_lattice.engine.interrupts import Interrupted, take_pending
    from warp_lattice.view.replay import FileView

    shown = FileView(args.file, args.host, args.port)
    print(f"warp-lattice: view of {args.file} ({shown.describe()}) at {shown.url}; Ctrl-C closes it",
          file=sys.stderr, flush=True)
    import threading

    try:
        threading.Event().wait()
    except Interrupted:
        take_pending()
    finally:
        shown.close()
    return 0
