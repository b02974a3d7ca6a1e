"""Atomic file writes and up-front checks that an output path can be written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import OutputError


def check_writable(path: str | Path, suffixes: tuple[str, ...] | None = None) -> Path:
    """Fail now, with one line, if ``path`` cannot be created (missing folder, no permission, bad suffix)."""
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"output {str(path)!r} must end in one of {', '.join(suffixes)}")
    if path.is_dir():
        raise OutputError(f"output {str(path)!r} is a folder, not a file")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"output folder {str(folder)!r} does not exist")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".wl-check-", delete=True):
            pass
    except OSError as exc:
        raise OutputError(f"output {str(path)!r} cannot be written: {exc.strerror or exc}") from None
    return path


def check_writable_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check a file can be written in it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".wl-check-", delete=True):
            pass
    except OSError as exc:
        raise OutputError(f"output folder {str(path)!r} cannot be written: {exc.strerror or exc}") from None
    return path


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write to a temporary file beside ``path``, then rename: readers never see half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the mode open() would
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
