"""The resumable results store: one JSON file per finished run under ``results/runs/``.

Layout of ``results/``::

    experiment.json       the manifest: schema, fingerprint, configuration, parameters
    runs/n0020_s003.json  one finished run (see :mod:`.record`), written atomically

A run file is written to a temporary file beside it and renamed (``os.replace``), so a file
that exists is whole. A run is *done* when its file parses, says ``"complete": true``, and has
the store's fingerprint and its own task: resuming skips exactly those and redoes nothing else.
A file that is not done (unreadable, another fingerprint) is never deleted: it is moved aside
to ``runs/stale/`` before its run is redone.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from warp_lattice.errors import OutputError
from warp_lattice.experiment.tasks import SCHEMA, ExperimentConfig, Task


class ResultsStore:
    """The ``results/`` folder of one experiment."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs = self.root / "runs"

    # -- the manifest ---------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.root / "experiment.json"

    def manifest(self) -> dict | None:
        """The manifest, or None where there is none yet."""
        if not self.manifest_path.is_file():
            return None
        return json.loads(self.manifest_path.read_text())

    def open(self, config: ExperimentConfig, resume: bool) -> str:
        """Create or reopen the store for ``config``; returns its fingerprint.

        Raises ``OutputError`` where finished runs exist and ``resume`` is off (they would be
        mixed with, or lost to, a new experiment), or where the store holds another experiment.
        """
        fingerprint = config.fingerprint()
        try:
            self.runs.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"results folder {str(self.root)!r} cannot be created: {exc.strerror or exc}") from None
        old = self.manifest()
        finished = sum(1 for _ in self.runs.glob("*.json"))
        if finished and not resume:
            raise OutputError(f"{str(self.root)!r} already holds an experiment ({finished} run files); pass "
                              f"--resume to continue it, or choose another --out")
        if finished and old is not None and (old.get("schema") != SCHEMA or old.get("fingerprint") != fingerprint):
            raise OutputError(f"{str(self.root)!r} holds an experiment with other parameters (fingerprint "
                              f"{old.get('fingerprint')} != {fingerprint}); choose another --out")
        if old is not None and old.get("fingerprint") != fingerprint:
            old = None  # an empty store of another experiment: nothing to keep
        seen = old or {}
        counts = sorted(set(seen.get("config", {}).get("counts", [])) | set(config.counts))
        seeds = sorted(set(seen.get("config", {}).get("seeds", [])) | set(config.seeds))
        manifest = {"schema": SCHEMA, "fingerprint": fingerprint, "config": {**config.as_dict(), "counts": counts,
                                                                            "seeds": seeds},
                    "parameters": config.parameters()}
        write_json_atomic(self.manifest_path, manifest)
        return fingerprint

    # -- runs -----------------------------------------------------------------------------
    def path(self, task: Task) -> Path:
        return self.runs / f"{task.key}.json"

    def is_done(self, task: Task, fingerprint: str) -> bool:
        """Whether ``task``'s file exists, is whole and complete, and belongs to this experiment."""
        rec = self._read(self.path(task))
        return rec is not None and _matches(rec, task, fingerprint)

    def pending(self, tasks: list[Task], fingerprint: str) -> list[Task]:
        """The tasks not done yet; files in the way of a pending task are moved to ``runs/stale/``."""
        out = []
        for t in tasks:
            if self.is_done(t, fingerprint):
                continue
            p = self.path(t)
            if p.exists():
                stale = self.runs / "stale"
                stale.mkdir(exist_ok=True)
                os.replace(p, stale / f"{p.stem}.{os.getpid()}.json")
            out.append(t)
        return out

    def write(self, record: dict) -> Path:
        """Store one finished run (atomically)."""
        task = record["task"]
        path = self.runs / f"{Task(task['scene'], int(task['nodes']), int(task['seed'])).key}.json"
        write_json_atomic(path, record)
        return path

    def records(self, fingerprint: str | None = None) -> Iterator[dict]:
        """Every complete run record (of ``fingerprint``, if given), ordered by node count, then seed."""
        recs = []
        for p in sorted(self.runs.glob("*.json")):
            rec = self._read(p)
            if rec is None or rec.get("complete") is not True:
                continue
            if fingerprint is not None and rec.get("fingerprint") != fingerprint:
                continue
            recs.append(rec)
        recs.sort(key=lambda r: (r["task"]["nodes"], r["task"]["seed"]))
        yield from recs

    @staticmethod
    def _read(path: Path) -> dict | None:
        try:
            rec = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return rec if isinstance(rec, dict) else None


def _matches(rec: dict, task: Task, fingerprint: str) -> bool:
    t = rec.get("task") or {}
    return (rec.get("complete") is True and rec.get("schema") == SCHEMA and rec.get("fingerprint") == fingerprint
            and t.get("nodes") == task.nodes and t.get("seed") == task.seed)


def write_json_atomic(path: str | Path, data) -> None:
    """JSON to a temporary file beside ``path``, fsync, then ``os.replace``: never half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, separators=(",", ":"), allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
