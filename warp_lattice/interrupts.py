"""SIGINT / SIGTERM during a run: finish the iteration, then stop cleanly.

:class:`StopOnSignals` installs handlers (main thread only; elsewhere Python delivers signals to
the main thread anyway and a ``KeyboardInterrupt`` is caught by the loop) and restores the
previous ones on exit. The first signal sets :attr:`StopOnSignals.signal_name`, which the loop
polls once per iteration; a second one raises ``KeyboardInterrupt`` at once, for a user who
does not want to wait for the iteration to end.
"""

from __future__ import annotations

import signal
import threading

SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None)) if s is not None)


class StopOnSignals:
    """Context manager: ``with StopOnSignals() as stop: ... if stop.signal_name: break``."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.signal_name: str = ""
        self._previous: dict[int, object] = {}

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
        if self.signal_name:
            raise KeyboardInterrupt
        self.signal_name = signal.Signals(signum).name
