"""``run --view``: a server thread that draws the feed's latest frame, and the panel's pause, resume and stop.

The thread takes the newest frame from the :class:`~warp_lattice.view.feed.LiveFeed` (frames the browser had
no time for are skipped, never queued) and draws it, then rests so that drawing takes at most ``DUTY`` of its
time (its CPU time); the run never waits for it. The nodes are drawn from every frame it takes; the struts
(some 10 times dearer at 100,000 nodes) are redrawn only where their own share of the duty allows, so a large
lattice's nodes move at the feed's rate while its struts follow every second or so.
"""

from __future__ import annotations

import threading
import time

from warp_lattice.view.feed import LiveFeed
from warp_lattice.view.server import LatticeView

DUTY = 0.08
"""The share of the time the server thread may spend drawing (it waits after a dear frame): on a machine of few
cores it competes with the run."""
STRUT_SHARE = 0.5
"""The part of ``DUTY`` the struts' redraws may take; the nodes' draws keep to the rest."""


def panel_lines(info: dict, frame, struts_iteration: int | None = None) -> list[str]:
    """The panel's lines for a live frame: phase, iteration, l0, valence range, max |v|, compressions; the
    iteration of the struts drawn (``struts_iteration``, else the frame's) where it is older."""
    lines = [f"**{info.get('phase', '')}**" + ("  (paused)" if info.get("paused") else ""),
             f"iteration {info.get('iteration', 0):,}"]
    struts_of = frame.edges_iteration if struts_iteration is None else struts_iteration
    if struts_of is not None and frame.iteration is not None and struts_of < frame.iteration:
        lines[-1] += f" (struts of {struts_of:,})"
    lines.append(f"l0 {info.get('l0', 0.0):.4g}")
    if "valence" in info:
        lines.append(f"valence {info['valence'][0]}..{info['valence'][1]}")
    lines.append(f"max |v| {info.get('max_speed', 0.0):.3g}")
    done, count = info.get("compressions", 0), info.get("count")
    lines.append(f"compressions {done}" + (f" / {count}" if count is not None else ""))
    if "converged" in info:
        lines.append("converged" if info["converged"] else "not converged")
    return lines


class LiveView:
    """The view of a running simulation: a :class:`LatticeView`, its buttons, and the thread that feeds it."""

    def __init__(self, feed: LiveFeed, host: str = "127.0.0.1", port: int | None = None, title: str = "warp-lattice"):
        self.feed = feed
        self.view = LatticeView(host, port, title=title)
        gui = self.view.server.gui
        self.pause_button = gui.add_button("Pause")
        self.resume_button = gui.add_button("Resume", visible=False)
        self.stop_button = gui.add_button("Stop (as Ctrl-C: whole files, interrupted: true)", color="red")
        self.pause_button.on_click(lambda _: self._pause())
        self.resume_button.on_click(lambda _: self._resume())
        self.stop_button.on_click(lambda _: self._stop())
        self._thread = threading.Thread(target=self._pump, name="warp-lattice-view", daemon=True)
        self._closing = threading.Event()
        self._envelope_set = False
        self._drawn = 0
        self._next_struts = 0.0
        self.draw_cpu_s = 0.0
        """CPU seconds the thread spent drawing (its share of a core)."""

    @property
    def url(self) -> str:
        return self.view.url

    def start(self) -> LiveView:
        self._thread.start()
        return self

    def _pause(self) -> None:
        self.feed.pause()
        self.pause_button.visible, self.resume_button.visible = False, True

    def _resume(self) -> None:
        self.feed.resume()
        self.pause_button.visible, self.resume_button.visible = True, False

    def _stop(self) -> None:
        if self.feed.stop():
            self.stop_button.disabled = self.pause_button.disabled = self.resume_button.disabled = True

    def _pump(self) -> None:
        seen = 0
        while not self._closing.is_set():
            seen, frame = self.feed.take(seen, timeout=0.2)
            if frame is None:
                if self.feed.finished.is_set() and self.feed.sequence == seen:
                    self.pause_button.disabled = self.stop_button.disabled = True
                    self._closing.wait(0.2)
                continue
            if not self._envelope_set and self.feed.envelope is not None:
                self.view.set_envelope(self.feed.envelope)
                self._envelope_set = True
            start, cpu = time.perf_counter(), time.thread_time()
            struts = start >= self._next_struts or self.feed.finished.is_set()
            edges_iteration = frame.edges_iteration if frame.edges_iteration is not None else frame.iteration
            struts_of = edges_iteration if struts else self.view.shown["struts_iteration"]
            strut_s = self.view.show(frame, panel_lines(frame.info, frame, struts_of), struts=struts)
            spent = time.thread_time() - cpu  # the thread's CPU time: what it takes from the run (its waits for
            self.draw_cpu_s += spent  # the interpreter beside a busy loop are not)
            self._drawn = seen
            if struts:
                self._next_struts = start + strut_s / (STRUT_SHARE * DUTY)
            rest_until = start + max(spent - strut_s, 0.0) / ((1.0 - STRUT_SHARE) * DUTY)
            while time.perf_counter() < rest_until and not self.feed.finished.is_set():
                if self._closing.wait(min(0.1, max(rest_until - time.perf_counter(), 0.0))):
                    break

    def close(self) -> None:
        """Draw what is left in the slot, stop the thread and the server."""
        for _ in range(50):
            if self._drawn >= self.feed.sequence or not self._thread.is_alive():
                break
            self._closing.wait(0.1)
        self._closing.set()
        self._thread.join(timeout=5)
        self.view.close()

    def summary(self) -> str:
        """One line: frames sent, their rate, and what the last one held."""
        s = self.view.shown
        it = f" (iteration {s['iteration']:,})" if s["iteration"] is not None else ""
        return (f"view: {self.view.sent:,} updates sent, {self.view.rate():.1f} a second; the last held "
                f"{s['nodes']:,} of {s['nodes_total']:,} nodes, {s['struts']:,} of {s['struts_total']:,} struts{it}")
