"""The browser's scene and panel (viser): nodes, coloured struts, the translucent envelope, the pad or the inset.

:class:`LatticeView` owns one :class:`viser.ViserServer` (its client is bundled with the package: the page
needs no network) and draws :class:`~warp_lattice.view.frames.Frame` s into it. It remembers what it drew
(:attr:`LatticeView.shown`) and how many frames it sent and when, for the closing line and the tests.
"""

from __future__ import annotations

import contextlib
import io
import socket
import threading
import time

import numpy as np

from warp_lattice.errors import LatticeError
from warp_lattice.view.frames import (
    NODE_BUDGET,
    STRUT_BUDGET,
    Frame,
    Normaliser,
    drawn_caption,
    inset_vertices,
    node_points,
    strut_arrays,
)

ENVELOPE_RGB, ENVELOPE_OPACITY = (153, 178, 217), 0.15
PAD_RGB, PAD_OPACITY = (230, 140, 40), 0.35
NODE_RGB = (31, 31, 31)
DEFAULT_PORT = 8080


def check_port(host: str, port: int) -> None:
    """One line when ``port`` on ``host`` cannot be served (in use, or not a port)."""
    if not 0 < port < 65536:
        raise LatticeError(f"--port {port} is not a port (1 to 65535)")
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            raise LatticeError(f"--port {port}: cannot serve on {host}:{port} ({exc.strerror or exc}); give "
                               "another --port") from None


class LatticeView:
    """A viser server showing one lattice at a time, with a panel of numbers and optional buttons."""

    def __init__(self, host: str = "127.0.0.1", port: int | None = None, title: str = "warp-lattice",
                 node_budget: int = NODE_BUDGET, strut_budget: int = STRUT_BUDGET):
        import viser

        if port is not None:
            check_port(host, port)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: stdout is the command's, the URL is ours
            self.server = viser.ViserServer(host=host, port=DEFAULT_PORT if port is None else port, label=title,
                                            verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.configure_default_lights()
        self.server.initial_camera.position = (0.55, -0.75, 0.45)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        self.budgets = (node_budget, strut_budget)
        self.norm: Normaliser | None = None
        self._lock = threading.Lock()
        self.node_cloud = self._struts = self._envelope = self._inset = self._pad = None
        self._env = None
        self._inset_shown = None
        self.status = self.server.gui.add_markdown(f"**{title}**")
        self.caption = self.server.gui.add_markdown("")
        self.shown = {"nodes": 0, "struts": 0, "nodes_total": 0, "struts_total": 0, "iteration": None,
                      "struts_iteration": None}
        """What the scene holds now: the nodes of ``iteration``, the struts of ``struts_iteration`` (the older of
        their positions' and their pairs' iteration when they were drawn)."""
        self.sent = 0
        self.struts_sent = 0
        """Frames sent, and of them those that redrew the struts."""
        self._times: list[float] = []

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.server.get_port()}/"

    def rate(self) -> float:
        """Frames sent a second over the last ones (0 before two)."""
        t = self._times[-50:]
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    def set_envelope(self, envelope, lo=None, hi=None) -> None:
        """The translucent envelope (or none), and the normalisation from its box (or from ``lo``/``hi``)."""
        if envelope is not None:
            b = envelope.bounds
            lo, hi = b[0], b[1]
        self.norm = Normaliser.of_box(lo, hi)
        self._env = envelope
        if envelope is not None:
            self._envelope = self.server.scene.add_mesh_simple(
                "/envelope", self.norm(envelope.vertices), np.asarray(envelope.faces, np.int32),
                color=ENVELOPE_RGB, opacity=ENVELOPE_OPACITY, side="double", flat_shading=True)
            lo_v, hi_v = self.norm(np.stack([lo, hi]))
            size = (float(hi_v[0] - lo_v[0]) * 1.1, float(hi_v[1] - lo_v[1]) * 1.1, 0.002)
            self._pad = self.server.scene.add_box("/pad", color=PAD_RGB, dimensions=size, opacity=PAD_OPACITY,
                                                  position=(0.0, 0.0, float(hi_v[2])), visible=False)

    def show(self, frame: Frame, lines: list[str], struts: bool = True) -> float:
        """Draw ``frame`` and put ``lines`` (markdown) in the panel; with ``struts`` False only its nodes (the
        struts drawn last stay: at 100,000 nodes they cost some 10 times the nodes). Returns the CPU seconds of
        this thread the struts took (0 without them; CPU time, not wall: a thread beside a busy loop waits for
        the interpreter far longer than it works)."""
        if self.norm is None:
            p = np.asarray(frame.positions).reshape(-1, 3)
            self.set_envelope(None, p.min(axis=0) if len(p) else np.zeros(3), p.max(axis=0) if len(p) else np.ones(3))
        node_budget, strut_budget = self.budgets
        view = self.norm(np.asarray(frame.positions).reshape(-1, 3))  # once, for the nodes and the struts
        points, nodes_total = node_points(view, node_budget), len(view)
        struts = struts or self._struts is None
        start = time.thread_time()
        if struts:
            segments, colors, struts_total = strut_arrays(frame.edges, view, strut_budget)
        strut_s = time.thread_time() - start
        scene = self.server.scene
        with self._lock, self.server.atomic():
            if self.node_cloud is None:
                self.node_cloud = scene.add_point_cloud("/nodes", points, NODE_RGB, point_size=0.006,
                                                        point_shape="circle", precision="float16")
            else:
                self.node_cloud.points = points
            start = time.thread_time()
            if self._struts is None:
                self._struts = scene.add_line_segments("/struts", segments, colors, thickness=1.5,
                                                       thickness_units="screen")
            elif struts:
                self._struts.points = segments
                self._struts.colors = colors
            strut_s += time.thread_time() - start
            self._show_press(frame)
            s = self.shown
            if struts:
                drawn_at = frame.iteration if frame.edges_iteration is None else frame.edges_iteration
                s.update(struts=len(segments), struts_total=struts_total, struts_iteration=drawn_at)
            s.update(nodes=len(points), nodes_total=nodes_total, iteration=frame.iteration)
            caption = drawn_caption(s["nodes"], s["nodes_total"], s["struts"], s["struts_total"])
            self.status.content = "  \n".join(lines)
            self.caption.content = f"**{caption}**" if "subset" in caption else caption
        self.sent += 1
        self.struts_sent += struts
        self._times.append(time.perf_counter())
        return strut_s

    def _show_press(self, frame: Frame) -> None:
        """The pad at its height (below the envelope's top), or the contracted envelope's picture."""
        if self._pad is not None:
            top = self._env.bounds[1][2]
            pressing = frame.pad_height is not None and frame.pad_height < top - 1e-9 and not frame.inset
            self._pad.visible = bool(pressing)
            if pressing:
                self._pad.position = (0.0, 0.0, float(self.norm(np.array([[0.0, 0.0, frame.pad_height]]))[0, 2]))
        if self._env is not None and frame.inset != self._inset_shown:
            self._inset_shown = frame.inset
            if frame.inset > 0:
                verts = self.norm(inset_vertices(self._env.vertices, self._env.faces, frame.inset))
                if self._inset is None:
                    self._inset = self.server.scene.add_mesh_simple(
                        "/inset", verts, np.asarray(self._env.faces, np.int32), color=PAD_RGB, opacity=PAD_OPACITY,
                        side="double", flat_shading=True)
                else:
                    self._inset.vertices = verts
                    self._inset.visible = True
            elif self._inset is not None:
                self._inset.visible = False

    def close(self) -> None:
        """Stop the server (quietly: viser says so on stdout, which is the command's)."""
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
