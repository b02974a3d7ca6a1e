"""What to run: the experiment's configuration and its tasks, one (scene, nodes, seed) each.

Everything here is plain data (strings, ints, dicts), so a task pickles cheaply to a Dask
worker and its scene is built there.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field

from warp_lattice.experiment.counts import THESIS_COUNTS, THESIS_SEEDS
from warp_lattice.scene.registry import Scene, load_scene

SCHEMA = "warp_lattice.experiment/1"
"""Version tag of the run files and the manifest; a store of another schema is not resumed."""


@dataclass(frozen=True)
class Task:
    """One run: ``nodes`` nodes, random seed ``seed``, in ``scene`` with ``overrides`` applied."""

    scene: str
    nodes: int
    seed: int
    overrides: Mapping[str, Mapping] = field(default_factory=dict)
    """Parameter sections applied to every run, as for :meth:`Scene.replace` (not nodes/seed)."""

    @property
    def key(self) -> str:
        """File-name-safe id, unique within an experiment: ``n0020_s003``."""
        return f"n{self.nodes:04d}_s{self.seed:03d}"

    def build_scene(self) -> Scene:
        """The scene of this run (loads the mesh lazily, on first use of its envelope)."""
        sections = {k: dict(v) for k, v in self.overrides.items()}
        sim = {**sections.pop("simulation", {}), "nodes": self.nodes, "seed": self.seed}
        return load_scene(self.scene).replace(simulation=sim, **sections)

    def as_dict(self) -> dict:
        return {"scene": self.scene, "nodes": self.nodes, "seed": self.seed}


@dataclass(frozen=True)
class ExperimentConfig:
    """The population: a scene, node counts, seeds, parameter overrides and the analysis switches.

    Defaults are the thesis's experiment: the cube of side 1000, the 82 counts of
    :data:`~.counts.THESIS_COUNTS`, seeds 1-5, three compressions, a log row every 500
    iterations (the scene's ``output.every``).
    """

    scene: str = "cube"
    counts: tuple[int, ...] = THESIS_COUNTS
    seeds: tuple[int, ...] = tuple(range(1, THESIS_SEEDS + 1))
    overrides: Mapping[str, Mapping] = field(default_factory=dict)
    """Parameter sections for every run, e.g. ``{"compression": {"count": 1}, "output": {"every": 250}}``."""
    device: str = "cpu"
    """Warp device of the runs (``cpu``, ``cuda``, ``cuda:K``); see :func:`.cluster.worker_device`."""
    truss: bool = True
    rigidity: bool = True

    def __post_init__(self):
        object.__setattr__(self, "counts", tuple(sorted({int(n) for n in self.counts})))
        object.__setattr__(self, "seeds", tuple(sorted({int(s) for s in self.seeds})))
        sections = {str(k): dict(v) for k, v in self.overrides.items()}
        for section in sections.values():
            section.pop("nodes", None)
            section.pop("seed", None)
        object.__setattr__(self, "overrides", sections)

    def tasks(self) -> list[Task]:
        """Every (nodes, seed) run, node count ascending then seed."""
        return [Task(self.scene, n, s, self.overrides) for n in self.counts for s in self.seeds]

    def parameters(self) -> dict:
        """The full parameter set every run shares (the scene's, overridden), less nodes and seed."""
        params = Task(self.scene, self.counts[0] if self.counts else 4, 0, self.overrides).build_scene().params
        d = params.to_dict()
        d["simulation"] = {k: v for k, v in d["simulation"].items() if k not in ("nodes", "seed")}
        return d

    def fingerprint(self) -> str:
        """Hash of what makes two runs comparable: scene, shared parameters, analysis switches.

        Counts, seeds and device are left out: resuming with more counts or seeds, or on another
        device, adds to the same population.
        """
        blob = json.dumps({"schema": SCHEMA, "scene": self.scene, "parameters": self.parameters(),
                           "truss": self.truss, "rigidity": self.rigidity}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def as_dict(self) -> dict:
        return {"scene": self.scene, "counts": list(self.counts), "seeds": list(self.seeds),
                "overrides": self.overrides, "device": self.device, "truss": self.truss, "rigidity": self.rigidity}
