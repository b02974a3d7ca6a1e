"""warp-lattice: run, scenes, analyze, solidify, reference, experiment, view (one subcommand each).

Exit status (``run``; the other commands use 0, 2, 3 and 130/143 alike):

- 0: the run converged (the last compression done, the lattice at rest);
- 1: it did not converge within ``max_iterations`` (the report says ``converged: false`` and its phase);
- 2: bad input, found before the run starts (one line on stderr: ``warp-lattice: error: ...``);
- 3: a runtime failure, a fault detected once the run was under way (a runtime invariant, a buffer that cannot
  grow, an output that cannot be written; one line, or a traceback for an internal error: please report it);
- 4: the run ended, but an output could not be written (a full disk, a folder that became read-only: one line
  per file, naming it and what survives of it; the other outputs, the report at least, are still written);
- 130 / 143 / 129: interrupted by SIGINT (Ctrl-C) / SIGTERM / SIGHUP; 141: stdout was closed before the command
  finished.
"""

from __future__ import annotations

import contextlib
import sys
import warnings

from warp_lattice.cli.commands import _analyze, _experiment, _reference, _scenes, _solidify
from warp_lattice.cli.common import (  # noqa: F401  (the codes, imported from here)
    EPILOG,
    EXIT_BAD_INPUT,
    EXIT_CONVERGED,
    EXIT_NOT_CONVERGED,
    EXIT_OUTPUT_FAILED,
    EXIT_RUN_FAILED,
    EXIT_SIGHUP,
    EXIT_SIGINT,
    EXIT_SIGPIPE,
    EXIT_SIGTERM,
)
from warp_lattice.cli.parser import _parser
from warp_lattice.cli.run import _run
from warp_lattice.cli.view import _view
from warp_lattice.errors import LatticeError, RunFailure


def main(argv: list[str] | None = None) -> int:
    import signal

    from warp_lattice.engine.interrupts import (
        EXIT_CODES,
        SIGNALS,
        Interrupted,
        defer_signals,
        raise_on_signals,
        take_pending,
    )

    previous = {sig: signal.getsignal(sig) for sig in SIGNALS}
    xfsz = getattr(signal, "SIGXFSZ", None)  # a file-size limit (ulimit -f): the write fails with EFBIG instead
    previous_xfsz = signal.signal(xfsz, signal.SIG_IGN) if xfsz is not None and _main_thread() else None
    defer_signals()  # until the command is under way: a signal is noted, then answered with its line
    try:
        args = _parser().parse_args(argv)
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = _show_warning  # at once: a mesh warning should not wait for the end of the run
            if args.command == "run":  # the run takes the signals itself (stop after the iteration, checkpoint)
                code = _run(args)
            else:
                with raise_on_signals():
                    code = {"scenes": _scenes, "analyze": _analyze, "reference": _reference,
                            "experiment": _experiment, "solidify": _solidify,
                            "view": _view}[args.command](args)
        late = take_pending()  # a signal that a library swallowed: the command still ends as interrupted
        if late:
            print(f"warp-lattice: interrupted by {late}", file=sys.stderr)
            return EXIT_CODES.get(late, EXIT_SIGINT)
        return code
    except Interrupted as exc:
        take_pending()
        print(f"warp-lattice: interrupted by {exc.signal_name}", file=sys.stderr)
        return EXIT_CODES.get(exc.signal_name, EXIT_SIGINT)
    except RunFailure as exc:
        print(f"warp-lattice: error: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except LatticeError as exc:
        print(f"warp-lattice: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        late = take_pending()
        print(f"warp-lattice: interrupted{f' by {late}' if late else ''}", file=sys.stderr)
        return EXIT_CODES.get(late, EXIT_SIGINT)
    except BrokenPipeError:  # `... | head` closed stdout before the command was done
        from warp_lattice.progress import silence_stdout

        silence_stdout()
        return EXIT_SIGPIPE
    except Exception as exc:  # a bug: the traceback is for the report, the status is not 1 (that is "not converged")
        import traceback

        traceback.print_exc()
        print(f"warp-lattice: error: internal error ({type(exc).__name__}: {exc}); please report it with the "
              "traceback above", file=sys.stderr)
        return EXIT_RUN_FAILED
    finally:
        if _main_thread():
            for sig, handler in previous.items():
                if handler is not None:
                    signal.signal(sig, handler)
            if previous_xfsz is not None:
                signal.signal(xfsz, previous_xfsz)


def entry() -> None:
    """The ``warp-lattice`` process: :func:`main`, then its exit. A signal that comes once :func:`main` has
    answered, while the process tears down (atexit handlers, the libraries' finalisers), ends it at once with the
    signal's line and status, not by the signal's default action (killed without a word): every file is closed by
    then."""
    code = main()
    if _main_thread():
        import os
        import signal

        from warp_lattice.engine.interrupts import EXIT_CODES, SIGNALS

        def answer(signum, frame):
            name = signal.Signals(signum).name
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                print(f"warp-lattice: interrupted by {name}", file=sys.stderr, flush=True)
            os._exit(EXIT_CODES.get(name, EXIT_SIGINT))

        for sig in SIGNALS:
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, answer)
    sys.exit(code)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """User warnings as one line ``warp-lattice: warning: ...``; other categories are dropped."""
    if issubclass(category, UserWarning):
        print(f"warp-lattice: warning: {message}", file=sys.stderr, flush=True)
