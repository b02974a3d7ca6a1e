"""What every subcommand shares: the exit codes (the package docstring says what each means) and the check of an
optional dependency."""

from __future__ import annotations

from warp_lattice.errors import LatticeError

EXIT_CONVERGED, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_OUTPUT_FAILED = 0, 1, 2, 3, 4
EXIT_SIGHUP, EXIT_SIGINT, EXIT_SIGPIPE, EXIT_SIGTERM = 129, 130, 141, 143
EPILOG = ("exit status: 0 converged, 1 not converged, 2 bad input (before the run), 3 runtime failure (during the "
          "run), 4 an output could not be written, 130/143/129 interrupted (SIGINT/SIGTERM/SIGHUP)")


def _require(what: str, modules: tuple[str, ...], extra: str) -> None:
    """One line, before any work, when an optional dependency of ``what`` is not installed."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise LatticeError(f"{what} needs {', '.join(missing)}, not installed here: pip install -e '.[{extra}]'")
