"""Everything ``results/`` gets besides the run files, rebuilt from the store every time."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_lattice.analysis.summary import jsonable
from warp_lattice.experiment.aggregate import write_table
from warp_lattice.experiment.dataset import Dataset, build_dataset
from warp_lattice.experiment.engineered import packing_threshold, reference_rows
from warp_lattice.experiment.figures import write_figures
from warp_lattice.experiment.report import write_report
from warp_lattice.experiment.statements import check_statements
from warp_lattice.experiment.store import ResultsStore, write_json_atomic


def cube_side(manifest: dict) -> float | None:
    """The side of the experiment's cube, or None where the envelope is not the box primitive."""
    env = (manifest.get("parameters") or {}).get("envelope") or {}
    if env.get("mesh") or env.get("primitive") != "box":
        return None
    return float(env.get("size", 1000.0))


@dataclass
class StoredPopulation:
    """A store's complete runs and what their engineered references are built from."""

    manifest: dict
    records: list[dict]
    side: float | None
    """The experiment's cube side (None: the envelope is not the box primitive, no references)."""
    counts: list[int]
    threshold: dict | None
    """Appendix I.1's packing threshold in that cube (:func:`.engineered.packing_threshold`)."""

    def dataset(self, references: Sequence[dict]) -> Dataset:
        return build_dataset(self.records, references, self.threshold, self.manifest)


def stored_population(store: ResultsStore, fingerprint: str | None = None) -> StoredPopulation:
    """The complete runs of ``fingerprint`` (default: the store's own) with their cube and node counts."""
    manifest = store.manifest() or {}
    records = list(store.records(manifest.get("fingerprint") if fingerprint is None else fingerprint))
    side = cube_side(manifest)
    return StoredPopulation(manifest, records, side, sorted({r["task"]["nodes"] for r in records}),
                            packing_threshold(side) if side else None)


def reference_population(root: str | Path) -> StoredPopulation:
    """The stored population of the experiment in ``root`` for an ablation that rebuilds its references; raises
    :class:`~warp_lattice.errors.OutputError` (one line) where it has no complete runs or no engineered references
    (an envelope other than the box primitive)."""
    from warp_lattice.errors import OutputError

    pop = stored_population(ResultsStore(root))
    if not pop.records:
        raise OutputError(f"{root}: no complete runs in the store")
    if not pop.side:
        raise OutputError(f"{root}: not an experiment in the box primitive (no engineered references)")
    return pop


def write_outputs(store: ResultsStore, fingerprint: str, device: str = "cpu",
                  progress: Callable[[str], None] | None = None, run_info: dict | None = None,
                  ablations: Path | None = None) -> list[Path]:
    """Tables (CSV + JSON), references, PCA, correlations, statements, figures and ``report.md``; with
    ``ablations`` (a folder of ablation folders, :mod:`.ablations`) the report gets a section and a figure per
    ablation."""
    say = progress or (lambda _line: None)
    root = store.root
    pop = stored_population(store, fingerprint)
    say(f"aggregating {len(pop.records)} runs")
    refs = reference_rows(pop.side, pop.counts, device=device) if pop.side and pop.counts else []
    ds = pop.dataset(refs)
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
    section: list[str] = []
    if ablations is not None:
        from warp_lattice.experiment.ablations import ablation_section, draw_verdicts, figure_name, load_ablations
        from warp_lattice.experiment.statements import STATEMENTS

        found = load_ablations(ablations)
        order = [s[0] for s in STATEMENTS]
        report = {v.key: v.verdict for v in verdicts}
        for old in (root / "figures").glob("ablation_*.png"):  # an ablation removed since: its figure goes too
            old.unlink()
        drawn = {a.name: draw_verdicts(a, order, report, root / "figures" / figure_name(a)) for a in found}
        paths += drawn.values()
        section = ablation_section(found, order, report, drawn)
        say(f"{len(found)} ablations from {ablations}")
    paths.append(write_report(root / "report.md", ds, verdicts, figures, errors, run_info, section))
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
