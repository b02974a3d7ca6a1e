"""Everything ``results/`` gets besides the run files, rebuilt from the store every time."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..analysis.summary import jsonable
from .aggregate import write_table
from .dataset import Dataset, build_dataset
from .engineered import packing_threshold, reference_rows
from .figures import write_figures
from .report import write_report
from .statements import check_statements
from .store import ResultsStore, write_json_atomic


def cube_side(manifest: dict) -> float | None:
    """The side of the experiment's cube, or None where the envelope is not the box primitive."""
    env = (manifest.get("parameters") or {}).get("envelope") or {}
    if env.get("mesh") or env.get("primitive") != "box":
        return None
    return float(env.get("size", 1000.0))


def write_outputs(store: ResultsStore, fingerprint: str, device: str = "cpu",
                  progress: Callable[[str], None] | None = None, run_info: dict | None = None) -> list[Path]:
    """Tables (CSV + JSON), references, PCA, correlations, statements, figures and ``report.md``."""
    say = progress or (lambda _line: None)
    root = store.root
    manifest = store.manifest() or {}
    records = list(store.records(fingerprint))
    say(f"aggregating {len(records)} runs")
    side = cube_side(manifest)
    counts = sorted({r["task"]["nodes"] for r in records})
    refs = reference_rows(side, counts, device=device) if side and counts else []
    threshold = packing_threshold(side) if side else None
    ds = build_dataset(records, refs, threshold, manifest)
    paths = []
    paths += write_table(root, "runs", ds.runs)
    paths += write_table(root, "means", ds.means)
    paths += write_table(root, "logs", [r for rows in ds.logs.values() for r in rows])
    paths += write_table(root, "references", ds.references)
    paths += _write_population(root, ds)
    verdicts = check_statements(ds)
    paths += write_table(root, "statements", [v.__dict__ for v in verdicts])
    say("drawing figures")
    figures, errors = write_figures(ds, root / "figures", device=device)
    paths += figures
    paths.append(write_report(root / "report.md", ds, verdicts, figures, errors, run_info))
    say(f"report: {root / 'report.md'}")
    return paths


def _write_population(root: Path, ds: Dataset) -> list[Path]:
    out = []
    pca = {state: {k: (np.asarray(v).tolist() if not isinstance(v, list) else v) for k, v in p.items()}
           for state, p in ds.pca.items()}
    write_json_atomic(root / "pca.json", jsonable(pca))
    out.append(root / "pca.json")
    if ds.correlation is not None:
        labels, m = ds.correlation["labels"], np.asarray(ds.correlation["matrix"], float)
        rows = [{"measurement": labels[i], **{labels[j]: (None if np.isnan(m[i, j]) else float(m[i, j]))
                                               for j in range(len(labels))}} for i in range(len(labels))]
        out += write_table(root, "correlation", rows)
    return out
