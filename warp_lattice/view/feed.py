"""The run's side of the live view: a latest-value slot the loop writes at its own pace, pause, resume and stop.

:class:`LiveFeed` is handed to :func:`~warp_lattice.engine.simulate.simulate` as ``watch`` (and as a recorder, for the
envelope at the start and the final lattice at the end). Between iterations the loop asks :meth:`LiveFeed.due`
(a clock read); when it is due, :meth:`LiveFeed.tick` copies the positions (and the struts, when their cost fits)
into the slot, replacing what the server has not taken yet: the loop never waits for the browser. What the
hand-overs cost is kept within ``budget`` of the run's time: the positions at most ``rate`` a second and within
half the budget on their own (fewer a second only where copying them is dear), the struts refreshed from what the
positions leave of it. So a strut refresh dearer than the rest (a spring pass of its own at 100,000 nodes: 120 ms
against 2 ms on a GPU) spaces the refreshes of the struts, never the updates of the positions.

Pause holds the loop between iterations in short waits, so signals still reach the run; stop sends the process
SIGINT, the same clean interrupt as Ctrl-C (the run finishes the iteration, writes whole files, reports
``interrupted: true``).
"""

from __future__ import annotations

import os
import signal
import threading
import time

from warp_lattice.engine.result import Recorder
from warp_lattice.view.frames import Frame

RATE = 10.0
"""Hand-overs a second at most."""
BUDGET = 0.04
"""The share of the run's time the hand-overs may take."""
POSITIONS_SHARE = 0.5
"""The part of the budget the positions' copies may take on their own; the struts refresh from the rest."""


class LiveFeed(Recorder):
    """The slot between the run (writer) and the view's server thread (reader)."""

    def __init__(self, rate: float = RATE, budget: float = BUDGET, clock=time.perf_counter, stop_signal=True):
        self.interval, self.budget, self.clock = 1.0 / rate, budget, clock
        self.stop_signal = stop_signal
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self.sequence = 0
        """Frames written so far (the reader knows a new one by it)."""
        self.paused = threading.Event()
        self.stopping = threading.Event()
        self.finished = threading.Event()
        self.scene = None
        self.envelope = None
        self.press = None
        self.spent = 0.0
        """Seconds the hand-overs took, in the loop."""
        self.spent_positions = 0.0
        """Of which the positions' copies (the rest: the struts')."""
        self.handed = 0
        self.struts_handed = 0
        """Hand-overs, and of them those that refreshed the struts."""
        self._t0 = None
        self._next = 0.0
        self._edges = None
        self._edges_iteration = None
        self._edge_cost = 0.0

    # -- the recorder side: what the run is, and how it ended ----------------------------------------------------
    def begin(self, scene, result) -> None:
        self.scene, self.press = scene, result.press
        self.envelope = scene.envelope
        self._t0 = self.clock()

    def sample(self, snapshot) -> None:
        """The run's own samples carry the struts: the feed takes them for nothing."""
        if self._edges_iteration is None or snapshot.iteration >= self._edges_iteration:
            self._edges, self._edges_iteration = snapshot.lattice.edges, snapshot.iteration

    def end(self, result) -> None:
        if result.final is not None:
            snap = result.final
            info = {"phase": "interrupted" if result.interrupted else snap.phase, "iteration": snap.iteration,
                    "l0": snap.l0, "max_speed": snap.max_speed, "compressions": result.compressions,
                    "converged": result.converged}
            self._put(Frame(snap.lattice.positions, snap.lattice.edges, snap.iteration, snap.iteration,
                            snap.pad_height, snap.inset, info))
        self.finished.set()
        with self._cond:
            self._cond.notify_all()

    # -- the loop side ---------------------------------------------------------------------------------------
    def due(self) -> bool:
        """Whether :meth:`tick` has anything to do now (a clock read: cheap enough for every iteration)."""
        return self.paused.is_set() or self.clock() >= self._next

    def tick(self, iteration: int, controller, stats, l0: float, pad: float, inset: float, positions, springs,
             stopped=lambda: False) -> None:
        """Hand the lattice over (``positions()``, and ``springs()`` when it fits the budget or the run is paused),
        then hold the loop while paused and not ``stopped()``."""
        start = self.clock()
        paused = self.paused.is_set()
        if start >= self._next or paused:
            elapsed = max(start - (self._t0 if self._t0 is not None else start), 1e-9)
            x = positions()
            copied = self.clock() - start
            self.spent_positions += copied
            if self._edges is None or paused or self.spent + copied + self._edge_cost <= self.budget * elapsed:
                t = self.clock()
                self._edges, self._edges_iteration = springs(), iteration
                self._edge_cost = self.clock() - t
                self.struts_handed += 1
            from warp_lattice.progress import phase_label

            info = {"phase": phase_label(controller), "iteration": iteration, "l0": l0,
                    "valence": (stats.min_valence, stats.max_valence), "max_speed": stats.max_speed,
                    "compressions": controller.compressions, "count": controller.compression.count,
                    "paused": paused}
            self._put(Frame(x, self._edges, iteration, self._edges_iteration, pad, inset, info))
            self.spent += self.clock() - start
            self.handed += 1
            # the next one: at least an interval on, and late enough that the positions keep within their share of
            # the budget (the struts are refreshed above only while the whole keeps within it)
            self._next = start + max(self.interval, self.spent_positions / (POSITIONS_SHARE * self.budget) - elapsed)
        if paused:
            self._hold(stopped)

    def _hold(self, stopped) -> None:
        while self.paused.is_set() and not stopped() and not self.stopping.is_set():
            time.sleep(0.05)

    def _put(self, frame: Frame) -> None:
        with self._cond:
            self._frame = frame
            self.sequence += 1
            self._cond.notify_all()

    # -- the reader side ---------------------------------------------------------------------------------------
    def take(self, after: int, timeout: float) -> tuple[int, Frame | None]:
        """(sequence, frame) once a frame newer than ``after`` is there, or (after, None) after ``timeout``."""
        with self._cond:
            self._cond.wait_for(lambda: self.sequence > after or self.finished.is_set(), timeout)
            if self.sequence > after:
                return self.sequence, self._frame
            return after, None

    def pause(self) -> None:
        self.paused.set()

    def resume(self) -> None:
        self.paused.clear()

    def stop(self) -> bool:
        """Stop the run as Ctrl-C does (once; False if already asked or finished)."""
        if self.stopping.is_set() or self.finished.is_set():
            return False
        self.stopping.set()
        self.paused.clear()
        if self.stop_signal:
            os.kill(os.getpid(), signal.SIGINT)
        return True
