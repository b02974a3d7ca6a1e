"""Named sets of parameter values (``--preset NAME``): a pace and its waits chosen as one.

Order, lowest first: the scene file, the preset, ``--set``, the named flags (``--nodes`` ...). ``thesis``: the
thesis's fixed pace and still test (every default); ``fast``: the spacing pace with the adaptive waits measured in
``bench/NOTES.md`` ("Where the waits go"): a step per spacing at any N, a still test that lets 10 % of the nodes creep
at the growth's end and the last relax and 49 % in the holds and the relaxes between, the let-be ending its phase's
refill, a pad stroke of at most 5,000 iterations, and the fill check of a settled refill in the last relax (rule
12). A TOML file of sections (any but ``[envelope]``, which belongs to a scene; top-level ``name`` and
``description`` are allowed) is a preset too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from warp_lattice.errors import ParamError
from warp_lattice.scene.fields import _suggest

PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "thesis": {"controller": {"pace": "thesis", "still_fraction": 0.0, "still_fraction_between": -1.0,
                              "let_be_holds_l0": False, "spacing_pad_stroke": 0,
                              "refill_settled_check": False, "refill_settled_check_last": False}},
    "fast": {"controller": {"pace": "spacing", "still_fraction": 0.1, "still_fraction_between": 0.49,
                            "let_be_holds_l0": True, "spacing_pad_stroke": 5000,
                            "refill_settled_check": True, "refill_settled_check_last": True}},
}
_TOP_LEVEL = ("name", "description")


def preset_values(name: str | None) -> dict[str, dict[str, Any]]:
    """The sections of a named preset or of a preset TOML file (a copy, checked against the parameters: a bad key
    or value is one line naming the file); ``{}`` for ``None``."""
    if name is None:
        return {}
    if not str(name).strip():
        raise ParamError(f"--preset is empty: one of {', '.join(PRESETS)}, or a .toml file of sections")
    if name in PRESETS:
        return {section: dict(values) for section, values in PRESETS[name].items()}
    path = Path(name)
    if path.is_dir():
        raise ParamError(f"preset file {name!r} is a folder, not a TOML file")
    if not (name.endswith(".toml") or path.is_file()):
        raise ParamError(f"unknown preset {name!r}{_suggest(name, PRESETS)}: one of {', '.join(PRESETS)}, or a .toml "
                         "file of sections")
    from warp_lattice.scene.params import Params
    from warp_lattice.scene.toml_input import load_toml

    data = {k: v for k, v in load_toml(name, what="preset file").items() if k not in _TOP_LEVEL}
    for section, values in data.items():
        if not isinstance(values, dict):
            raise ParamError(f"preset file {name!r}: {section!r} is not a section ([{section}] ...)")
        if section == "envelope":
            raise ParamError(f"preset file {name!r}: [envelope] belongs to a scene file, not a preset")
    try:
        Params().replace(**data)
    except ParamError as exc:
        raise ParamError(f"preset file {name!r}: {exc}") from None
    return data


def merged(*layers: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Sections of several layers, later keys over earlier ones (a preset, then ``--set``)."""
    out: dict[str, dict[str, Any]] = {}
    for layer in layers:
        for section, values in layer.items():
            out.setdefault(section, {}).update(values)
    return out
