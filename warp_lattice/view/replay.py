"""``warp-lattice view FILE``: any output the readers take, in the browser.

A USD of a run gets a slider over its time samples and a switch between the timeline and its before/after
states (the stage is opened once; each move of the slider reads one sample); a lattice JSON or an export folder
is one lattice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from warp_lattice.analysis.readers import USD_SUFFIXES, LatticeReadError, checked_lattice, load_lattice
from warp_lattice.view.frames import Frame
from warp_lattice.view.server import LatticeView

TIMELINE = "timeline"


class UsdTimeline:
    """A run's USD, opened once: its time samples, its states, and the lattice at either."""

    def __init__(self, path: Path):
        from pxr import Usd

        first = load_lattice(path)  # every check of the reader, and the envelope
        self.path, self.envelope, self.states = path, first.lattice.envelope, first.states
        self.stage = Usd.Stage.Open(str(path))
        self.samples = [float(t) for t in self.stage.GetPrimAtPath("/Lattice/Nodes").GetAttribute("points")
                        .GetTimeSamples()]

    def frame(self, choice: str, index: int) -> Frame:
        """The timeline's sample ``index``, or the state named ``choice``."""
        from pxr import Usd

        if choice == TIMELINE:
            code, root = Usd.TimeCode(self.samples[index]), "/Lattice"
        else:
            code, root = Usd.TimeCode.Default(), f"/Lattice/States/{choice}"
        pos = np.asarray(self.stage.GetPrimAtPath(f"{root}/Nodes").GetAttribute("points").Get(code), np.float64)
        raw = self.stage.GetPrimAtPath(f"{root}/Struts").GetAttribute("warp_lattice:nodeIndices").Get(code)
        edges = np.asarray(raw, np.int64).reshape(-1, 2) if raw is not None else np.zeros((0, 2), np.int64)
        lattice = checked_lattice(pos.reshape(-1, 3), edges, None, repr(str(self.path)))
        info = self.stage.GetPrimAtPath(root)
        values = {}
        for name in ("iteration", "l0", "phase"):
            attr = info.GetAttribute(f"warp_lattice:{name}") if info else None
            values[name] = attr.Get(code) if attr and attr.HasValue() else None
        return Frame(lattice.positions, lattice.edges, values["iteration"], values["iteration"], info={
            "phase": values["phase"], "iteration": values["iteration"], "l0": values["l0"], "time": code})


def frame_lines(source: str, frame: Frame, where: str) -> list[str]:
    """The panel's lines for a frame read from a file."""
    info = frame.info
    lines = [f"**{source}**", where]
    if info.get("phase"):
        lines.append(f"phase {info['phase']}")
    if info.get("iteration") is not None:
        lines.append(f"iteration {int(info['iteration']):,}")
    if info.get("l0") is not None:
        lines.append(f"l0 {float(info['l0']):.4g}")
    valence = np.bincount(np.asarray(frame.edges).ravel(), minlength=len(frame.positions))
    if len(valence):
        lines.append(f"valence {int(valence.min())}..{int(valence.max())}")
    return lines


class FileView:
    """The view of one output file: a :class:`LatticeView` and, for a USD timeline, its slider and switch."""

    def __init__(self, path: str | Path, host: str = "127.0.0.1", port: int | None = None):
        self.path = Path(path)
        if self.path.suffix.lower() in USD_SUFFIXES and not self.path.is_dir():
            self.timeline = UsdTimeline(self.path)
            envelope, frame = self.timeline.envelope, None
        else:
            self.timeline = None
            loaded = load_lattice(self.path)
            envelope = loaded.lattice.envelope
            frame = Frame(loaded.lattice.positions, loaded.lattice.edges, loaded.iteration, loaded.iteration,
                          info={"l0": loaded.l0})
        self.view = LatticeView(host, port, title=f"warp-lattice view: {self.path.name}")
        if envelope is not None:
            self.view.set_envelope(envelope)
        if self.timeline is None:
            self.view.show(frame, frame_lines(self.path.name, frame, loaded.format))
            return
        t = self.timeline
        if not t.samples and not t.states:
            raise LatticeReadError(f"{str(self.path)!r} has neither time samples nor states")
        gui = self.view.server.gui
        options = ([TIMELINE] if t.samples else []) + list(t.states)
        self.choice = gui.add_dropdown("show", options, initial_value=options[0])
        last = max(len(t.samples) - 1, 0)
        self.slider = gui.add_slider("sample", 0, max(last, 1), 1, last, disabled=last == 0 or options[0] != TIMELINE)
        self.choice.on_update(lambda _: self.select(self.choice.value, int(self.slider.value)))
        self.slider.on_update(lambda _: self.select(self.choice.value, int(self.slider.value)))
        self.select(options[0], last)

    @property
    def url(self) -> str:
        return self.view.url

    def select(self, choice: str, index: int) -> None:
        """Show the timeline's sample ``index`` or a state."""
        t = self.timeline
        index = min(max(index, 0), max(len(t.samples) - 1, 0))
        frame = t.frame(choice, index)
        if hasattr(self, "slider"):
            self.slider.disabled = choice != TIMELINE or len(t.samples) < 2
        where = (f"sample {index + 1} of {len(t.samples)} (time {t.samples[index]:g})" if choice == TIMELINE
                 else f"state {choice}")
        self.view.show(frame, frame_lines(self.path.name, frame, where))

    def describe(self) -> str:
        s = self.view.shown
        what = f"{s['nodes_total']:,} nodes, {s['struts_total']:,} struts"
        if self.timeline is not None:
            t = self.timeline
            what += f"; {len(t.samples)} time samples" + (f", states {', '.join(t.states)}" if t.states else "")
        return what

    def close(self) -> None:
        self.view.close()
