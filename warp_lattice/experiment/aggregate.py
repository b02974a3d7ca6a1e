"""Tables from the store: one row per run and state, the per-count means, the logs; CSV and JSON.

Units: lengths and displacements in scene units (the cube of side 1000), strains in %,
times in seconds. Column names follow the analysis dicts they come from.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from warp_lattice.experiment.record import STATES
from warp_lattice.experiment.store import write_json_atomic

MAX_VALENCE_COLUMN = 12
"""Valence histogram columns ``valence_0`` .. ``valence_12`` (more where a lattice has more)."""

# (column, path in a state's analysis); a missing or skipped section gives None
ANALYSIS_COLUMNS: tuple[tuple[str, str], ...] = (
    ("springs", "geometry.springs"),
    ("laman", "topology.laman"),
    ("laman_excess", "topology.laman_excess"),
    ("mean_length", "geometry.mean_length"),
    ("mean_abs_deviation", "geometry.mean_abs_deviation"),
    ("mean_abs_deviation_pct", "geometry.mean_abs_deviation_pct"),
    ("min_length", "geometry.min_length"),
    ("max_length", "geometry.max_length"),
    ("nearest_neighbour_mean", "geometry.nearest_neighbour.mean"),
    ("average_valence", "topology.average_valence"),
    ("min_valence", "topology.min_valence"),
    ("max_valence", "topology.max_valence"),
    ("components", "topology.components"),
    ("rigidity_rank", "rigidity.rank"),
    ("rigidity_mechanisms", "rigidity.mechanisms"),
    ("rigidity_self_stresses", "rigidity.self_stresses"),
    ("rigid", "rigidity.rigid"),
    ("angle_min_deg", "considerations.angles.min"),
    ("angle_mean_smallest_deg", "considerations.angles.mean_smallest"),
    ("clearance_min_rel", "considerations.clearance.min_distance_rel"),
    ("conformance_max_rel", "considerations.conformance.max_distance_rel"),
    ("conformance_mean_rel", "considerations.conformance.mean_distance_rel"),
    ("strain_pct", "structure_dynamic.mean_abs_strain_pct"),
    ("max_strain_pct", "structure_dynamic.max_abs_strain_pct"),
    ("displacement", "structure_dynamic.mean_displacement"),
    ("max_displacement", "structure_dynamic.max_displacement"),
    ("centroid_displacement", "structure_dynamic.centroid_displacement_norm"),
    ("compressed", "structure_dynamic.compressed"),
    ("tensioned", "structure_dynamic.tensioned"),
    ("compression_tension_ratio", "structure_dynamic.compression_tension_ratio"),
    ("floor_nodes", "structure_dynamic.floor_nodes"),
    ("truss_mechanism", "truss.mechanism"),
    ("truss_max_displacement_m", "truss.self_weight.max_displacement_m"),
    ("truss_max_abs_stress_mpa", "truss.self_weight.max_abs_stress_mpa"),
    ("truss_lateral_max_displacement_m", "truss.lateral.max_displacement_m"),
)

LOG_COLUMNS = ("iteration", "phase", "l0", "pad_height", "max_speed", "springs", "mean_length", "mean_abs_deviation",
               "mean_abs_deviation_pct", "average_valence", "min_valence", "max_valence")

STD_COLUMNS = ("springs", "mean_length", "mean_abs_deviation_pct", "average_valence", "strain_pct", "displacement",
               "centroid_displacement", "compression_tension_ratio")
"""Columns whose spread across seeds the means table also gives (``<column>_std``, sample std)."""


def dig(d: Mapping | None, path: str):
    """``d["a"]["b"]`` for ``"a.b"``; None where any step is missing (or a section was skipped)."""
    for part in path.split("."):
        if not isinstance(d, Mapping) or part not in d:
            return None
        d = d[part]
    return d


def analysis_row(analysis: Mapping, nodes: int) -> dict:
    """The scalar columns of one lattice's analysis, the valence histogram, and ``strain_per_node_pct``."""
    row = {col: dig(analysis, path) for col, path in ANALYSIS_COLUMNS}
    hist = list(dig(analysis, "topology.valence_histogram") or [])
    for v in range(max(MAX_VALENCE_COLUMN + 1, len(hist))):
        row[f"valence_{v}"] = hist[v] if v < len(hist) else 0
    s = row["strain_pct"]
    row["strain_per_node_pct"] = s / nodes if isinstance(s, (int, float)) and nodes else None
    return row


def run_rows(records: Iterable[Mapping]) -> list[dict]:
    """One row per run and state (``before_compression``, ``after_compression``) present."""
    rows = []
    for rec in records:
        t = rec["task"]
        for state in STATES:
            st = (rec.get("states") or {}).get(state)
            if not st:
                continue
            row = {"nodes": t["nodes"], "seed": t["seed"], "state": state, "converged": rec.get("converged"),
                   "phase": rec.get("phase"), "run_iterations": rec.get("iterations"),
                   "compressions": rec.get("compressions"), "wall_time_s": rec.get("wall_time_s"),
                   "analysis_time_s": rec.get("analysis_time_s"), "device": rec.get("device"),
                   "worker": (rec.get("worker") or {}).get("name"), "state_iteration": st.get("iteration"),
                   "l0": st.get("l0")}
            row.update(analysis_row(st.get("analysis") or {}, int(t["nodes"])))
            rows.append(row)
    return rows


def log_rows(records: Iterable[Mapping]) -> list[dict]:
    """The runs' logs, long format: one row per run and log sample."""
    out = []
    for rec in records:
        t = rec["task"]
        for entry in rec.get("log") or []:
            out.append({"nodes": t["nodes"], "seed": t["seed"], **{c: entry.get(c) for c in LOG_COLUMNS}})
    return out


def _num(v) -> float:
    if v is None or isinstance(v, str):
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def mean_rows(rows: Sequence[Mapping], group: Sequence[str] = ("nodes", "state")) -> list[dict]:
    """Per group (node count and state): the mean over seeds of every numeric column, as the thesis does.

    ``runs`` is the number of runs averaged; ``converged`` the fraction that converged; each mean
    skips runs where the value is missing (e.g. no compressed/tensioned ratio without tension);
    ``<column>_std`` (sample standard deviation, 0 for one run) for :data:`STD_COLUMNS`.
    """
    skip = {*group, "seed", "phase", "device", "worker"}
    groups: dict[tuple, list[Mapping]] = {}
    for r in rows:
        groups.setdefault(tuple(r[g] for g in group), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple((str(x) if isinstance(x, str) else x) for x in k)):
        members = groups[key]
        row = dict(zip(group, key, strict=True))
        row["runs"] = len(members)
        cols = [c for c in members[0] if c not in skip]
        for c in cols:
            vals = [_num(m.get(c)) for m in members]
            vals = [v for v in vals if math.isfinite(v)]
            row[c] = sum(vals) / len(vals) if vals else None
            if c in STD_COLUMNS:
                row[f"{c}_std"] = _std(vals)
        out.append(row)
    return out


def _std(vals: Sequence[float]) -> float | None:
    if not vals:
        return None
    if len(vals) == 1:
        return 0.0
    m = sum(vals) / len(vals)
    return math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))


def write_table(folder: Path, stem: str, rows: Sequence[Mapping]) -> list[Path]:
    """``{stem}.csv`` (header = union of keys in first-seen order, empty cells for None) and ``{stem}.json``."""
    folder.mkdir(parents=True, exist_ok=True)
    cols = list(dict.fromkeys(k for r in rows for k in r))
    csv_path, json_path = folder / f"{stem}.csv", folder / f"{stem}.json"
    tmp = csv_path.with_name(f".{csv_path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: ("" if r.get(c) is None else _cell(r.get(c))) for c in cols})
    tmp.replace(csv_path)
    write_json_atomic(json_path, [{c: _clean(r.get(c)) for c in cols} for r in rows])
    return [csv_path, json_path]


def _cell(v):
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return v


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
