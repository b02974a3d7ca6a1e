"""The run report (JSON): what ran, whether it converged, the before/after states, the log."""

from __future__ import annotations

import json
import platform
from pathlib import Path

from warp_lattice import __version__
from warp_lattice.engine.result import Recorder, Result
from warp_lattice.scene.run_length import iteration_limit


def report_dict(result: Result, scene, extra_states: dict | None = None) -> dict:
    """A JSON-ready dict of a :class:`Result` (see README "Outputs" for the fields)."""
    sc = result.scale
    states = {}
    for name, snap in result.states.items():
        states[name] = snap.measurements()  # iteration, l0, phase and the measurements
        if name in result.fill:
            states[name]["fill"] = result.fill[name]
        if extra_states and name in extra_states:
            states[name]["analysis"] = extra_states[name]
    return {
        "warp_lattice": __version__,
        "run_id": result.run_id or None,
        "resumed_from": result.resumed_from or None,
        "scene": result.scene,
        "scene_file": str(scene.path) if scene.path else None,
        "envelope": {"source": scene.envelope.source, "volume": scene.envelope.volume, "L": sc.L,
                     "bounds": scene.envelope.bounds.tolist()},
        "nodes": result.nodes,
        "seed": result.seed,
        "device": result.device,
        "host": platform.node(),
        "iterations": result.iterations,
        "converged": result.converged,
        "interrupted": result.interrupted,
        "phase": result.phase,
        "compressions": result.compressions,
        "wall_time_s": result.wall_time_s,
        "iteration_limit": iteration_limit(scene),
        "scale": {"L": sc.L, "spacing": sc.spacing, "factor": sc.factor, "l0_step": sc.l0_step, "v_eps": sc.v_eps,
                  "pad_step": sc.pad_step, "l0_start": sc.l0_start},
        "compression": result.press.as_dict() if result.press else None,
        "controller_rules": result.counters,
        "spring_buffer_regrowths": result.spring_buffer_regrowths,
        "stepping": result.stepping,
        "resident_iterations": result.resident_iterations,
        "resident_stops": result.resident_stops,
        "list_builds": result.list_builds,
        "parameters": scene.params.to_dict(),
        "states": states,
        "final": ({**result.final.measurements(), "fill": result.fill.get("final")} if result.final else None),
        "unfilled": result.unfilled,
        "kept": result.kept,
        "bracing": result.bracing,
        "log": result.log,
    }


class ReportRecorder(Recorder):
    """Writes the report at each before/after state and at the end (atomically)."""

    wants_lattices = False  # (the report's samples are the log rows)

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.scene = None
        self.extra_states: dict = {}
        self.failure: dict | None = None

    def begin(self, scene, result: Result) -> None:
        self.scene = scene

    def state(self, name, snapshot) -> None:
        pass

    def end(self, result: Result) -> None:
        """Written at the end of the run; one that fails is noted in ``failure`` (the run's other files are still
        written; the command line tries again, and says so)."""
        from warp_lattice.errors import OutputError
        from warp_lattice.files import os_error_words

        try:
            write_json(self.path, report_dict(result, self.scene, self.extra_states))
        except (OSError, OutputError) as exc:
            self.failure = {"path": str(self.path), "error": os_error_words(exc)}


def write_json(path: str | Path, data: dict) -> None:
    from warp_lattice.files import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=1, default=_plain) + "\n")


def _plain(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
