"""Every file the tool writes goes through :func:`atomic_write`; every file it reads is checked by :func:`check_input`.

The writer makes a temporary file with a unique name (``tempfile.mkstemp``: concurrent runs writing the same target
never share it) in the target's folder, never longer than the folder allows for a name (the target's name is cut to
fit), writes it, flushes it to disk, gives it the mode a plain ``open()`` would and renames it over the target: a
reader, a crash or a full disk never leaves half a file, and a failed write leaves the previous file as it was. A
failure is an :class:`OSError` naming the target (never the temporary name) with the system's words; for text
the whole content is written by Python, so the error is the system's, not a library's.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from warp_lattice.errors import LatticeError, OutputError

TEMP_MARK = ".tmp"
"""Temporary files are ``.NAME.XXXXXXXX.tmp[.suffix]`` beside their target."""


def name_max(folder: str | Path) -> int:
    """The longest file name (bytes) the file system of ``folder`` allows (255 where it cannot be asked)."""
    try:
        return int(os.pathconf(str(folder), "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def fitting_name(folder: str | Path, stem: str, tail: str) -> str:
    """``stem + tail``, the stem cut so that the name fits the folder's limit (a name derived from another)."""
    limit = name_max(folder if Path(folder).is_dir() else ".")
    while stem and len(os.fsencode(stem + tail)) > limit:
        stem = stem[:-1]
    return stem + tail


def check_name(path: str | Path, what: str = "output") -> Path:
    """One line when the name of ``path`` is longer than its folder's file system allows."""
    path = Path(path)
    limit = name_max(_folder(path)) if _folder(path).is_dir() else 255
    size = len(os.fsencode(path.name))
    if size > limit:
        raise OutputError(f"{what} name {path.name[:40]!r}... is {size} bytes long; the file system allows {limit}: "
                          "use a shorter name")
    return path


def check_writable(path: str | Path, suffixes: tuple[str, ...] | None = None) -> Path:
    """Fail now, with one line, if ``path`` cannot be created (missing folder, no permission, a name too long, a
    read-only file, a bad suffix)."""
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"output {str(path)!r} must end in one of {', '.join(suffixes)}")
    check_name(path)
    if path.is_dir():
        raise OutputError(f"output {str(path)!r} is a folder, not a file")
    folder = _folder(path)
    if not folder.is_dir():
        raise OutputError(f"output folder {str(folder)!r} does not exist")
    _check_folder_writable(folder, f"output {str(path)!r}")
    if os.path.lexists(path):
        mode = os.lstat(path).st_mode
        if not stat.S_ISREG(mode):
            raise OutputError(f"output {str(path)!r} exists and is not a regular file ({_kind(mode)})")
        if not mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH) or not os.access(path, os.W_OK):
            raise OutputError(f"output {str(path)!r} is read-only: make it writable or choose another name")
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
        check_name(path, "output folder")
        path.mkdir(parents=True, exist_ok=True)
        _check_folder_writable(path, f"output folder {str(path)!r}")
        with tempfile.NamedTemporaryFile(dir=path, prefix=".wl-check-", delete=True):
            pass
    except OSError as exc:
        raise OutputError(f"output folder {str(path)!r} cannot be written: {exc.strerror or exc}") from None
    return path


def _check_folder_writable(folder: Path, what: str) -> None:
    """A folder without write permission bits is read-only, for root too (who could write it anyway)."""
    if not os.stat(folder).st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH):
        raise OutputError(f"{what} cannot be written: its folder {str(folder)!r} is read-only")


def temp_name_parts(path: Path) -> tuple[str, str]:
    """(prefix, suffix) of a temporary name for ``path`` that, with mkstemp's 8 random characters, fits the
    folder's name limit; the suffix keeps the target's suffix (the USD library picks the format by it)."""
    suffix = f"{TEMP_MARK}{path.suffix}"
    room = name_max(_folder(path)) - len(os.fsencode(suffix)) - 8 - 2  # the dots, the random part
    stem = path.name
    while len(os.fsencode(stem)) > max(room, 1):
        stem = stem[:-1]
    return f".{stem}.", suffix


def atomic_write(path: str | Path, write: Callable[[Path, object], None], binary: bool = True) -> Path:
    """Write ``path`` through a unique temporary file beside it, then rename: ``write(tmp_path, fh)`` fills the
    open file ``fh`` (or writes ``tmp_path`` itself, a library's export, and ignores ``fh``). Any failure removes
    the temporary file and leaves the target as it was; an OSError names the target."""
    path = Path(path)
    folder = _folder(path)
    prefix, suffix = temp_name_parts(path)
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=suffix)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else "utf-8") as fh:
            write(tmp, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the mode open() would
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename != str(path):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) atomically: readers never see half a file."""
    atomic_write(path, lambda tmp, fh: fh.write(text), binary=False)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    atomic_write(path, lambda tmp, fh: fh.write(data))


def os_error_words(exc: BaseException) -> str:
    """What went wrong, without the file's name (the message names it already)."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return os_error_line(exc)


def os_error_line(exc: BaseException) -> str:
    """One line for a failed write: ``'F': the system's words`` (a library's long message cut to its cause)."""
    if isinstance(exc, OSError):
        where = f"{exc.filename!r}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}"
    text = str(exc)
    found = re.search(r"Error occurred writing file: ([^'\n]+)", text)
    if found:
        return found.group(1).strip()
    return text.strip().splitlines()[0][:300] if text.strip() else type(exc).__name__


def _kind(mode: int) -> str:
    for test, word in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder")):
        if test(mode):
            return word
    return "not a regular file"


def check_input(path: str | Path, what: str, error: type[LatticeError] = LatticeError,
                max_bytes: float | None = None, empty_ok: bool = False) -> Path:
    """``path`` is a regular file that exists, is not empty and is at most ``max_bytes``; else one ``error`` line.
    Never opens the file (a FIFO or a device would block, or never end)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise error(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise error(f"{what} {str(path)!r} is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise error(f"{what} {str(path)!r} is {_kind(mode)}, not a regular file")
    size = os.stat(path).st_size
    if size == 0 and not empty_ok:
        raise error(f"{what} {str(path)!r} is an empty file")
    if max_bytes is not None and size > max_bytes:
        from warp_lattice.record.usd_size import human

        raise error(f"{what} {str(path)!r} is {human(size)}, more than the {human(max_bytes)} it may take")
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
