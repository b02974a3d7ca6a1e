"""The checks every parameter goes through: its declared type (int -> float widened), a finite float, its
allowed range, and a known section and key (with a suggestion where one is close)."""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from typing import Any

from warp_lattice.errors import ParamError

SECTION_NAMES: dict[str, str] = {}
"""A section dataclass's name -> its TOML section (filled in by :mod:`warp_lattice.scene.params`)."""


def _build(cls, values: dict[str, Any], section: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        if key not in fields:
            raise ParamError(f"unknown key {section}.{key}{_suggest(key, fields)}")
        kwargs[key] = _coerce(value, fields[key].type, f"{section}.{key}")
    return cls(**kwargs)


def _coerce(value: Any, type_name: str, where: str) -> Any:
    expected = {"int": int, "float": float, "bool": bool, "str": str}[type_name]
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, int, float)):  # NumPy scalars
        value = int(value) if isinstance(value, numbers.Integral) else float(value)
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if expected is int and isinstance(value, float) and value.is_integer():
        value = int(value)
    if type(value) is not expected:
        raise ParamError(f"{where} must be {type_name}, got {type(value).__name__} {value!r}")
    if expected is float and not math.isfinite(value):
        raise ParamError(f"{where} must be finite, got {value!r}")
    return value


def _check_fields(obj) -> None:
    """Every field of a section dataclass has its declared type (int -> float is widened) and floats are finite;
    runs first in each ``__post_init__``, so direct construction is checked like TOML input."""
    section = SECTION_NAMES.get(type(obj).__name__, type(obj).__name__)
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        coerced = _coerce(value, f.type, f"{section}.{f.name}")
        if coerced is not value:
            object.__setattr__(obj, f.name, coerced)


def _check(ok: bool, where: str, value: Any, what: str) -> None:
    if not ok:
        raise ParamError(f"{where} = {value!r} {what}")


def _suggest(key: str, options) -> str:
    close = difflib.get_close_matches(key, list(options), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
