"""The ablations beside a report: each folder's verdicts per setting, a figure of them, and the report's section.

An ablation is a folder holding ``ablation.toml`` (and its README and results)::

    title = "The damping, 0.95 against 0.99"
    question = "The thesis gives two dampings; does the choice move a verdict?"
    command = "warp-lattice experiment --out d099 --seeds 1 --set simulation.damping=0.99"
    default = "0.95"                       # the label of the setting the others are compared with

    [[setting]]
    label = "0.95"
    source = "d095/statements.csv"         # an experiment's statements.csv, relative to the folder
    seeds = 1

    [[setting]]
    label = "0.99, 5 seeds"
    source = "d099_5seeds/statements.csv"
    seeds = 5
    against = "report"                     # compared with the report's own verdicts, not the default

    [[setting]]
    label = "1e-3"
    source = "gravity.json"                # or a JSON file and the path to its {key: {"verdict": ...}} mapping
    key = ["ratios", "0.001", "verdicts"]
    seeds = 5

A verdict moves where a setting's verdict and the one it is compared with are both "agrees" or "differs" and
not the same; a statement a setting does not judge, or cannot test, moves nothing.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from warp_lattice.errors import OutputError
from warp_lattice.files import check_input
from warp_lattice.scene.toml_input import load_toml

TOML = "ablation.toml"
JUDGED = ("agrees", "differs")
VERDICTS = (*JUDGED, "not testable")
REPORT = "report"
KEYS = ("title", "question", "command", "default", "setting")
SETTING_KEYS = ("label", "source", "key", "seeds", "against")


@dataclass(frozen=True)
class Setting:
    """One column of an ablation: its label, its verdicts by statement key, its seeds and what it is compared with
    (another setting's label, or ``"report"``)."""

    label: str
    verdicts: Mapping[str, str]
    seeds: int
    against: str


@dataclass(frozen=True)
class Ablation:
    """One ablation folder, read: ``name`` is the folder's name, ``settings`` its columns in the file's order."""

    name: str
    folder: Path
    title: str
    question: str
    command: str
    default: str
    settings: tuple[Setting, ...]

    def moves(self, report: Mapping[str, str]) -> list[tuple[str, str, str, str]]:
        """(statement key, setting label, its verdict, the verdict it is compared with), for every verdict that
        moves; ``report`` is the report's verdicts by key."""
        by_label = {s.label: s.verdicts for s in self.settings}
        out = []
        for s in self.settings:
            base = report if s.against == REPORT else by_label[s.against]
            if s.label == s.against:
                continue
            for key, verdict in s.verdicts.items():
                other = base.get(key)
                if verdict in JUDGED and other in JUDGED and verdict != other:
                    out.append((key, s.label, verdict, other))
        return out


def _known(spec: Mapping, keys: Sequence[str], where: str) -> None:
    unknown = sorted(set(spec) - set(keys))
    if unknown:
        raise OutputError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(keys)})")


def _text(spec: Mapping, key: str, where: str) -> str:
    value = spec.get(key)
    if not isinstance(value, str) or not value.strip():
        raise OutputError(f"{where}: '{key}' must be a non-empty string")
    return value


def _verdicts(folder: Path, spec: Mapping, where: str) -> dict[str, str]:
    """The setting's verdicts by statement key, from a statements.csv or a JSON mapping."""
    source = check_input(folder / _text(spec, "source", where), f"{where}: its source", OutputError, empty_ok=True)
    try:
        text = source.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise OutputError(f"{where}: {str(source)!r} is not UTF-8 text") from None
    if source.suffix == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
        if not rows or not {"key", "verdict"} <= set(rows[0]):
            raise OutputError(f"{where}: {str(source)!r} has no 'key' and 'verdict' columns")
        return _checked({r["key"]: r["verdict"] for r in rows}, source, where)
    try:
        node = json.loads(text)
    except json.JSONDecodeError as err:
        raise OutputError(f"{where}: {str(source)!r} is not valid JSON ({err.msg}, line {err.lineno})") from None
    path = spec.get("key", [])
    if not isinstance(path, list):
        raise OutputError(f"{where}: 'key' must be a list of the JSON path's names")
    for name in path:
        if isinstance(node, list) and str(name).isdigit() and int(name) < len(node):
            node = node[int(name)]
        elif isinstance(node, dict) and str(name) in node:
            node = node[str(name)]
        else:
            raise OutputError(f"{where}: {str(source)!r} has no {'/'.join(map(str, path))!r}")
    if not isinstance(node, dict) or not all(isinstance(v, dict) and "verdict" in v for v in node.values()):
        raise OutputError(f"{where}: {str(source)!r} at {'/'.join(map(str, path))!r} is not a mapping of verdicts")
    return _checked({k: v["verdict"] for k, v in node.items()}, source, where)


def _checked(verdicts: dict, source: Path, where: str) -> dict[str, str]:
    for key, verdict in verdicts.items():
        if verdict not in VERDICTS:
            raise OutputError(f"{where}: {str(source)!r} gives statement {key!r} the verdict {verdict!r} "
                              f"(one of {', '.join(VERDICTS)})")
    return verdicts


def load_ablation(folder: Path) -> Ablation:
    """The ablation of ``folder`` (its ``ablation.toml`` and the results it names); OutputError on one line."""
    folder = Path(folder)
    spec = load_toml(folder / TOML, "ablation file", OutputError)
    where = str(folder / TOML)
    _known(spec, KEYS, where)
    title, question, command = (_text(spec, k, where) for k in ("title", "question", "command"))
    default = _text(spec, "default", where)
    rows = spec.get("setting")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise OutputError(f"{where}: no [[setting]] tables")
    for k, r in enumerate(rows):
        _known(r, SETTING_KEYS, f"{where} setting {k + 1}")
    labels = [_text(r, "label", f"{where} setting {k + 1}") for k, r in enumerate(rows)]
    if len(set(labels)) != len(labels):
        raise OutputError(f"{where}: two settings share a label")
    if default not in labels:
        raise OutputError(f"{where}: the default {default!r} is none of the settings ({', '.join(labels)})")
    settings = []
    for r, label in zip(rows, labels, strict=True):
        at = f"{where} setting {label!r}"
        seeds = r.get("seeds", 1)
        if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
            raise OutputError(f"{at}: 'seeds' must be a positive integer")
        against = r.get("against", default)
        if against != REPORT and against not in labels:
            raise OutputError(f"{at}: 'against' must be '{REPORT}' or a setting's label, not {against!r}")
        if against == label and label != default:
            raise OutputError(f"{at}: a setting cannot be compared with itself")
        settings.append(Setting(label, _verdicts(folder, r, at), seeds, against))
    return Ablation(folder.name, folder, title, question, command, default, tuple(settings))


def load_ablations(root: Path) -> list[Ablation]:
    """Every ablation folder under ``root`` (those holding ``ablation.toml``), by name."""
    root = Path(root)
    if not root.is_dir():
        raise OutputError(f"{str(root)!r} is not a folder of ablations")
    found = [load_ablation(p.parent) for p in sorted(root.glob(f"*/{TOML}"))]
    if not found:
        hint = " (it is one: give the folder above it)" if (root / TOML).exists() else ""
        raise OutputError(f"{str(root)!r} holds no ablation folder (a folder with {TOML}){hint}")
    return found


def draw_verdicts(ablation: Ablation, order: Sequence[str], report: Mapping[str, str], path: Path) -> Path:
    """A grid of the statements an ablation judges (rows, numbered as in the report) by its settings (columns,
    the report's own verdicts first): green agrees, red differs, grey not testable; a moved verdict is framed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    judged = {k for s in ablation.settings for k in s.verdicts}
    keys = [k for k in order if k in judged]
    moved = {(key, label) for key, label, _, _ in ablation.moves(report)}
    columns = [("this report", report, 5)] + [
        (s.label + ("\n(default)" if s.label == ablation.default else ""), s.verdicts, s.seeds)
        for s in ablation.settings]
    colour = {"agrees": "#4c9f70", "differs": "#d1495b", "not testable": "#c8c8c8"}
    fig, ax = plt.subplots(figsize=(1.6 + 1.25 * len(columns), 0.9 + 0.32 * max(len(keys), 2)))
    for c, (_, verdicts, _) in enumerate(columns):
        for r, key in enumerate(keys):
            v = verdicts.get(key)
            ax.add_patch(Rectangle((c, r), 1, 1, facecolor=colour.get(v, "white"), edgecolor="white", lw=1.5))
            glyph = {"agrees": "=", "differs": "x", "not testable": "?"}.get(v, "-")  # a cue beside the colour
            ax.text(c + 0.5, r + 0.5, glyph, ha="center", va="center", fontsize=8,
                    color="#888888" if v is None else "white")
            if c > 0 and (key, ablation.settings[c - 1].label) in moved:
                ax.add_patch(Rectangle((c + 0.06, r + 0.06), 0.88, 0.88, fill=False, edgecolor="black", lw=2.2))
    number = {k: n for n, k in enumerate(order, 1)}
    ax.set_xlim(0, len(columns))
    ax.set_ylim(len(keys), 0)
    ax.set_yticks([r + 0.5 for r in range(len(keys))], [f"{number[k]}  {k}" for k in keys], fontsize=8)
    ax.set_xticks([c + 0.5 for c in range(len(columns))],
                  [f"{name}" + ("" if seeds == 5 or c == 0 else f"\n{seeds} seed" + "s" * (seeds > 1))
                   for c, (name, _, seeds) in enumerate(columns)], fontsize=8)
    ax.xaxis.tick_top()
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)
    ax.legend(handles=[Patch(facecolor=colour["agrees"], label="= agrees"),
                       Patch(facecolor=colour["differs"], label="x differs"),
                       Patch(facecolor=colour["not testable"], label="? not testable"),
                       Patch(facecolor="white", edgecolor="black", lw=2, label="moved")],
              loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=4, fontsize=8, frameon=False)
    ax.set_title(ablation.title, fontsize=9, pad=6 + 11 * max(len(c[0].split("\n")) for c in columns))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_name(ablation: Ablation) -> str:
    return f"ablation_{ablation.name}.png"


def ablation_section(ablations: Sequence[Ablation], order: Sequence[str], report: Mapping[str, str],
                     figures: Mapping[str, Path]) -> list[str]:
    """The report's "Ablations" section: per ablation its folder, question, command, figure and the verdicts it
    moves."""
    number = {k: n for n, k in enumerate(order, 1)}
    lines = ["## Ablations", "",
             "Each ablation changes one thing and judges the statements again; its folder holds the command, the "
             "results and a README with what it shows. In each figure the first column is this report's verdicts, "
             "a framed cell a verdict that differs from the one its setting is compared with (the ablation's "
             "default, or this report where the setting says so: `against = \"report\"`), and a one-seed setting "
             "cannot test the statements about the seeds' spread.", ""]
    for ab in ablations:
        lines += [f"### {ab.title}", "", f"`{ab.folder}/`. {ab.question}", "", f"    {ab.command}", ""]
        if ab.name in figures:
            lines += [f"![{ab.name}](figures/{figures[ab.name].name})", ""]
        moves = ab.moves(report)
        if not moves:
            lines += [f"No verdict moves (default: {ab.default}).", ""]
            continue
        by_setting: dict[str, list[str]] = {}
        for key, label, verdict, other in moves:
            by_setting.setdefault(label, []).append(f"{number.get(key, '?')} ({key}) {other} -> {verdict}")
        lines += ["Verdicts that move: " + "; ".join(
            f"at {label} (against {next(s.against for s in ab.settings if s.label == label)}): " + ", ".join(texts)
            for label, texts in by_setting.items()) + ".", ""]
    return lines
