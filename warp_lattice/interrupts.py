"""SIGINT / SIGTERM during a run: finish the iteration, then stop cleanly.

:class:`StopOnSignals` installs handlers (main thread only; elsewhere Python delivers signals to
the main thread anyway and a ``KeyboardInterrupt`` is caught by the loop) and restores the
previous ones on exit. The first signal sets :attr:`StopOnSignals.signal_name`, which the loop
polls once per iteration; a second one raises ``KeyboardInterrupt`` at once, for a user who
does not want to wait for the iteration to end. Once the run writes its closing files
(:meth:`StopOnSignals.hold`), further signals are noted and wait: a file half written is what an
interrupt must never leave. :func:`raise_on_signals` turns SIGINT and SIGTERM into
:class:`Interrupted` for work after a run (analysis, figures), so SIGTERM there gets a message too.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None)) if s is not None)


class StopOnSignals:
    """Context manager: ``with StopOnSignals() as stop: ... if stop.signal_name: break``."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.signal_name: str = ""
        self.held: list[str] = []
        """Signals that came while held (the closing files were being written), in order."""
        self._holding = False
        self._previous: dict[int, object] = {}

    def hold(self) -> None:
        """From now on a signal is noted in :attr:`held` (and in :attr:`signal_name` if it is the first), never
        raised: the run is writing its closing files."""
        self._holding = True

    def __enter__(self) -> StopOnSignals:
        if self.enabled and threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                try:
                    self._previous[sig] = signal.signal(sig, self._handle)
                except (ValueError, OSError):  # not allowed here (embedded interpreter): keep the default
                    pass
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self._holding:
            self.held.append(name)
            self.signal_name = self.signal_name or name
            return
        if self.signal_name:
            raise KeyboardInterrupt
        self.signal_name = name


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM inside :func:`raise_on_signals`; ``signal_name`` says which."""

    def __init__(self, signal_name: str):
        super().__init__(signal_name)
        self.signal_name = signal_name


@contextlib.contextmanager
def raise_on_signals(enabled: bool = True):
    """Inside the block SIGINT and SIGTERM raise :class:`Interrupted` (main thread only; the previous handlers
    come back after)."""
    previous = {}

    def handle(signum, frame):
        raise Interrupted(signal.Signals(signum).name)

    if enabled and threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            try:
                previous[sig] = signal.signal(sig, handle)
            except (ValueError, OSError):
                pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
