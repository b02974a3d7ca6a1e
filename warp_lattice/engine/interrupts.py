"""SIGINT / SIGTERM / SIGHUP during a run: finish the iteration, then stop cleanly.

:class:`StopOnSignals` installs handlers (main thread only; elsewhere Python delivers signals to
the main thread anyway and a ``KeyboardInterrupt`` is caught by the loop) and restores the
previous ones on exit. The first signal sets :attr:`StopOnSignals.signal_name`, which the loop
polls once per iteration; a second one raises ``KeyboardInterrupt`` at once, for a user who
does not want to wait for the iteration to end. Once the run writes its closing files
(:meth:`StopOnSignals.hold`), further signals are noted and wait: a file half written is what an
interrupt must never leave. :func:`raise_on_signals` turns SIGINT and SIGTERM into
:class:`Interrupted` for work after a run (analysis, figures), so SIGTERM there gets a message too.
SIGHUP (a closed terminal or ssh session) is handled as SIGTERM is.

Start-up: while the command line starts (its imports, the checks, the kernels' compilation),
:func:`defer_signals` notes a signal instead of raising it (a library that catches BaseException
during its own imports would otherwise swallow it, and a traceback would be the answer elsewhere);
:class:`StopOnSignals` and :func:`raise_on_signals` take a noted signal as theirs when they begin,
and :func:`pending` lets the command line end with the promised line if a signal was swallowed
all the same. A second signal during start-up raises ``KeyboardInterrupt`` at once.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None),
                             getattr(signal, "SIGHUP", None)) if s is not None)
EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143, "SIGHUP": 129, "KeyboardInterrupt": 130}
"""The exit status of a command stopped by each signal (128 + its number)."""

_PENDING: list[str] = []
"""Signals noted by :func:`defer_signals`'s handler and not yet taken."""


def _noted(signum, frame) -> None:
    _PENDING.append(signal.Signals(signum).name)
    if len(_PENDING) > 1:  # the user insists: stop now
        raise KeyboardInterrupt


def defer_signals() -> bool:
    """From now on (main thread only) SIGINT, SIGTERM and SIGHUP are noted, not raised; True if installed."""
    if threading.current_thread() is not threading.main_thread():
        return False
    for sig in SIGNALS:
        try:
            signal.signal(sig, _noted)
        except (ValueError, OSError):
            return False
    return True


def pending() -> str:
    """The first signal noted and not yet taken ("" if none)."""
    return _PENDING[0] if _PENDING else ""


def take_pending() -> str:
    """The first signal noted, which the caller now handles (the notes are cleared)."""
    name = pending()
    _PENDING.clear()
    return name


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
            self.signal_name = take_pending()  # one that came during start-up: the loop stops before it begins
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
        _PENDING.append(signal.Signals(signum).name)  # noted too: if a library swallows the exception, it shows
        raise Interrupted(signal.Signals(signum).name)

    if enabled and threading.current_thread() is threading.main_thread():
        if pending():
            raise Interrupted(pending())
        for sig in SIGNALS:
            try:
                previous[sig] = signal.signal(sig, handle)
            except (ValueError, OSError):
                pass
    try:
        yield
    except Interrupted:
        _PENDING.clear()  # delivered: the caller has it
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
