"""The text a scene's parameters come from: a TOML scene file, and the CLI's ``--set SECTION.KEY=VALUE``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as the tomli package (declared for it)
    import tomli as tomllib

from warp_lattice.errors import ParamError

MAX_SCENE_BYTES = 16e6
"""The largest scene file read (a scene is a few hundred bytes)."""


def load_toml(path: str | Path, what: str = "scene file", error: type[Exception] = ParamError) -> dict[str, Any]:
    """Read a TOML file; a missing or unreadable file, or a syntax error, becomes one ``error`` naming it as
    ``what``."""
    from warp_lattice.files import check_input

    path = Path(path)
    if path.is_dir():
        raise error(f"{what} {str(path)!r} is a folder, not a TOML file")
    check_input(path, what, error, MAX_SCENE_BYTES, empty_ok=True)  # a FIFO would block the read
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{what} {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise error(f"{what} {str(path)!r} is a folder, not a TOML file") from None
    except OSError as exc:
        raise error(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"{what} {str(path)!r} is not a TOML text file (not UTF-8)") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{what} {str(path)!r} is nested too deeply") from None


def parse_assignments(pairs) -> dict[str, dict[str, Any]]:
    """``{"section": {"key": value}}`` from ``"section.key=value"`` strings (the CLI's ``--set``); the value is read
    as TOML (``3``, ``0.05``, ``true``, ``"pad"``), a bare word as a string. Sections and keys are checked where
    the parameters are built (one line, with a suggestion)."""
    out: dict[str, dict[str, Any]] = {}
    for pair in pairs:
        name, eq, text = str(pair).partition("=")
        section, dot, key = name.strip().partition(".")
        if not eq or not dot or not section or not key or not text.strip():
            raise ParamError(f"--set {pair!r}: expected SECTION.KEY=VALUE (e.g. controller.kick_max_fraction=0.05)")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out.setdefault(section, {})[key.strip()] = value
    return out

