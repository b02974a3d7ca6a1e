"""Checkpoints: the full state of a run in one ``.npz`` file, written atomically, read back to resume.

What a checkpoint holds, so that a resumed run on the CPU is bit-identical to an uninterrupted one:

- every Warp array of the :class:`~warp_lattice.engine.state.LatticeState` (positions, velocities,
  clearance, slot order ``ids``, Verlet candidate list, spring buffer...) in slot order, as
  stored on the device, and its plain counters (``regrowths``, ``candidate_slots``);
- the :class:`~warp_lattice.engine.stepper_io.StepperRecord` of the stepper (candidate-list bookkeeping, the
  last statistics); the cell grid is not saved (it is rebuilt from the temporary positions before
  every use);
- every field of the :class:`~warp_lattice.engine.controller.Controller` (phase, l0, pad, counters,
  jam-window counters, the key and counter of its draws);
- the loop's own numbers (iteration, mean valence of the last iteration, wall time so far), the
  log and the before/after states reached so far;
- the parameters, the scene's name and a digest of the envelope, checked on resume.

The state's arrays are captured generically (every ``wp.array`` attribute, every attribute that is a
number, a bool, a string, a tuple of those or a dataclass of those), so an array the kernels' owners
add is saved without a change here; the stepper's record is an explicit dataclass.

Layout of the file: arrays under ``state/NAME`` and ``snapshot/STATE/positions|edges``, and one
JSON document (``meta``, UTF-8 bytes as a uint8 array) with everything else. The file is written
to a temporary name beside the target, flushed to disk and renamed over it (``os.replace``), so
a reader (or a crash) never sees half a checkpoint.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from warp_lattice.errors import CheckpointError

FORMAT = "warp_lattice.engine.checkpoint"
VERSION = 2
_VERSION_NOTES = {1: " (version 1 drew the controller's random numbers from a NumPy Generator; this one's draws are "
                     "counter-based and would not continue it exactly: rerun from the start)"}
_CONTROLLER_SKIP = ("params", "compression", "scale", "fill_probe")


@dataclass
class Checkpoint:
    """A run's state at the end of one iteration (see the module docstring)."""

    iteration: int
    mean_valence: float
    state_arrays: dict[str, np.ndarray]
    state_plain: dict[str, Any]
    stepper_plain: dict[str, Any]
    controller: dict[str, Any]
    log: list[dict] = field(default_factory=list)
    snapshots: dict[str, dict] = field(default_factory=dict)
    """name -> {iteration, phase, l0, pad_height, max_speed, positions (N, 3) float64, edges (E, 2) int32}."""
    wall_time_s: float = 0.0
    scene: str = ""
    params: dict = field(default_factory=dict)
    envelope_digest: str = ""
    nodes: int = 0
    seed: int = 0
    device: str = ""
    reason: str = "periodic"
    """Why it was written: periodic, interrupt (SIGINT/SIGTERM) or end."""
    outputs: dict = field(default_factory=dict)
    """Paths of the run's outputs when it was written (informational)."""
    run_id: str = ""
    """The identity of the run that wrote it (its USD and its report record the same); "" in older checkpoints."""


def new_run_id() -> str:
    """A fresh run identity: 16 hexadecimal digits."""
    import uuid

    return uuid.uuid4().hex[:16]


def envelope_digest(envelope) -> str:
    """SHA-256 of the envelope's vertices and faces (the simulation frame)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(envelope.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(envelope.faces, np.int64).tobytes())
    return h.hexdigest()


# --- capture and restore -------------------------------------------------------------------------------------------


def capture_state(state) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(arrays, plain attributes) of a LatticeState, every array copied to the host as stored (slot order)."""
    if hasattr(state, "state_dict"):
        d = state.state_dict()
        return dict(d.get("arrays", {})), dict(d.get("plain", {}))
    import warp as wp

    arrays, plain = {}, {}
    for name, value in vars(state).items():
        if isinstance(value, wp.array):
            arrays[name] = value.numpy().copy()
        elif _is_plain(value):
            plain[name] = _to_json(value)
    return arrays, plain


def restore_state(state, arrays: dict[str, np.ndarray], plain: dict[str, Any]) -> bool:
    """Write saved arrays and counters into a freshly built LatticeState of the same N.

    Arrays of another size (a grown spring buffer or candidate list) are reallocated; returns
    whether any was, in which case the Stepper's recorded launches must be recorded again.
    """
    if hasattr(state, "load_state_dict"):
        return bool(state.load_state_dict({"arrays": arrays, "plain": plain}))
    import warp as wp

    reallocated = False
    for name, data in arrays.items():
        current = getattr(state, name, None)
        if not isinstance(current, wp.array):
            continue
        if current.ndim == 2 and data.ndim == 1:  # a candidate list saved flat, (S * N,), before the (S, N) layout
            n = int(getattr(state, "n", 0))
            data = data.reshape(-1, n) if n and data.size % n == 0 and data.size > 1 else data.reshape(1, -1)
        if tuple(current.numpy().shape) == tuple(data.shape):
            current.assign(data)
        else:
            setattr(state, name, wp.array(data, dtype=current.dtype, device=current.device))
            reallocated = True
    for name, value in plain.items():
        if hasattr(state, name) and _is_plain(getattr(state, name)):
            setattr(state, name, _from_json(value, getattr(state, name)))
    return reallocated


def capture_stepper(stepper) -> dict[str, Any]:
    """The one-world :class:`~warp_lattice.engine.stepper.Stepper`'s record
    (:class:`~warp_lattice.engine.stepper_io.StepperRecord`), plain."""
    from warp_lattice.engine.stepper_io import StepperRecord

    return StepperRecord.of(stepper).to_plain()


def restore_stepper(stepper, plain: dict[str, Any]) -> None:
    """Continue a fresh Stepper from a checkpoint's record (written by any version of the one-world stepper)."""
    from warp_lattice.engine.stepper_io import StepperRecord

    StepperRecord.from_plain(plain).restore_into(stepper)


def capture_controller(ctrl) -> dict[str, Any]:
    """Every field of a Controller (enums by value, dataclasses as dicts; its draws' key and counter among them)."""
    out = {}
    for f in dataclasses.fields(ctrl):
        if f.name in _CONTROLLER_SKIP:
            continue
        out[f.name] = _to_json(getattr(ctrl, f.name))
    return out


def restore_controller(ctrl, saved: dict[str, Any]) -> None:
    """Put a Controller (built with the same parameters) into the saved state, its draws' counter included."""
    try:
        for f in dataclasses.fields(ctrl):
            if f.name in _CONTROLLER_SKIP or f.name not in saved:
                continue
            like = getattr(ctrl, f.name)
            value = _from_json(saved[f.name], like)
            if isinstance(like, (int, float)) and not isinstance(like, bool) and (
                    isinstance(value, bool) or not isinstance(value, (int, float))):
                raise TypeError(f"{f.name} = {value!r} is not a number")
            setattr(ctrl, f.name, value)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"the checkpoint's controller state is not this version's ({exc})") from None


def _is_plain(value) -> bool:
    if isinstance(value, (bool, int, float, str, Enum)) or value is None:
        return True
    if isinstance(value, np.generic):
        return True
    if isinstance(value, tuple):
        return all(isinstance(v, (bool, int, float, str, np.generic)) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return all(_is_plain(getattr(value, f.name)) for f in dataclasses.fields(value))
    return False


def _to_json(value):
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return [_to_json(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


def _from_json(value, like):
    """``value`` (from JSON) in the type of ``like`` (the fresh object's attribute)."""
    if isinstance(like, Enum):
        return type(like)(value)
    if isinstance(like, tuple):
        return tuple(value)
    if dataclasses.is_dataclass(like) and not isinstance(like, type):
        return type(like)(**{k: _from_json(v, getattr(like, k)) for k, v in value.items()})
    return value


# --- files ---------------------------------------------------------------------------------------------------------


def write_checkpoint(path: str | Path, ckpt: Checkpoint) -> Path:
    """Write ``ckpt`` to ``path`` atomically (temporary file beside it, fsync, rename)."""
    path = Path(path)
    arrays = {f"state/{k}": v for k, v in ckpt.state_arrays.items()}
    snaps = {}
    for name, snap in ckpt.snapshots.items():
        arrays[f"snapshot/{name}/positions"] = np.asarray(snap["positions"], np.float64)
        arrays[f"snapshot/{name}/edges"] = np.asarray(snap["edges"], np.int32).reshape(-1, 2)
        snaps[name] = {k: v for k, v in snap.items() if k not in ("positions", "edges")}
    meta = {
        "format": FORMAT, "version": VERSION, "iteration": ckpt.iteration, "mean_valence": ckpt.mean_valence,
        "state_plain": ckpt.state_plain, "stepper_plain": ckpt.stepper_plain, "controller": ckpt.controller,
        "log": ckpt.log, "snapshots": snaps, "wall_time_s": ckpt.wall_time_s, "scene": ckpt.scene,
        "params": ckpt.params, "envelope_digest": ckpt.envelope_digest, "nodes": ckpt.nodes, "seed": ckpt.seed,
        "device": ckpt.device, "reason": ckpt.reason, "outputs": ckpt.outputs, "run_id": ckpt.run_id,
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta, default=_json_default, separators=(",", ":")).encode(), np.uint8)
    from warp_lattice.files import atomic_write

    atomic_write(path, lambda tmp, fh: np.savez(fh, **arrays))
    return path


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint; any problem (missing, not a checkpoint, truncated, another version) is one line."""
    from warp_lattice.files import check_input

    path = check_input(Path(path), "checkpoint", CheckpointError, empty_ok=True)  # (empty: "not an .npz archive")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "meta" not in data.files:
                raise CheckpointError(f"{str(path)!r} is not a warp_lattice checkpoint (no meta entry)")
            meta = json.loads(data["meta"].tobytes().decode())
            arrays = {k: data[k] for k in data.files if k != "meta"}
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, UnicodeDecodeError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, OSError) and not isinstance(exc, zipfile.BadZipFile) and exc.strerror:
            raise CheckpointError(f"checkpoint {str(path)!r} cannot be read: {exc.strerror}") from None
        if not zipfile.is_zipfile(path):  # NumPy would try it as a pickle and advise allow_pickle
            raise CheckpointError(f"checkpoint {str(path)!r} cannot be read: not an .npz archive (truncated, or "
                                  "another kind of file)") from None
        if "pickle" in str(exc):
            raise CheckpointError(f"{str(path)!r} is not a warp_lattice checkpoint (it holds pickled objects)") \
                from None
        raise CheckpointError(f"checkpoint {str(path)!r} cannot be read: {exc}") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is not a warp_lattice checkpoint")
    if meta.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {str(path)!r} has version {meta.get('version')}; this warp_lattice reads "
                              f"version {VERSION}{_VERSION_NOTES.get(meta.get('version'), '')}")
    try:
        return _checkpoint_of(meta, arrays)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        what = f"lacks {exc}" if isinstance(exc, KeyError) else f"holds a bad value ({exc})"
        raise CheckpointError(f"checkpoint {str(path)!r} {what}: it was not written by this warp_lattice, or was "
                              "altered") from None


def _checkpoint_of(meta: dict, arrays: dict) -> Checkpoint:
    if not isinstance(meta, dict):
        raise TypeError("its meta entry is not an object")
    snapshots = {}
    for name, info in dict(meta["snapshots"]).items():
        snapshots[name] = {**info, "positions": arrays[f"snapshot/{name}/positions"],
                           "edges": arrays[f"snapshot/{name}/edges"]}
    state_arrays = {k.removeprefix("state/"): v for k, v in arrays.items() if k.startswith("state/")}
    for key in ("state_plain", "stepper_plain", "controller", "params", "outputs"):
        if not isinstance(meta.get(key, {}), dict):
            raise TypeError(f"{key} is not an object")
    log = meta["log"]
    if not isinstance(log, list) or not all(isinstance(row, dict) and "iteration" in row for row in log):
        raise TypeError("log is not a list of rows with an iteration")
    return Checkpoint(
        iteration=_int(meta["iteration"], "iteration"), mean_valence=float(meta["mean_valence"]),
        state_arrays=state_arrays, state_plain=meta["state_plain"], stepper_plain=meta["stepper_plain"],
        controller=meta["controller"], log=meta["log"], snapshots=snapshots, wall_time_s=float(meta["wall_time_s"]),
        scene=str(meta["scene"]), params=meta["params"], envelope_digest=str(meta["envelope_digest"]),
        nodes=_int(meta["nodes"], "nodes"), seed=_int(meta["seed"], "seed"), device=str(meta["device"]),
        reason=str(meta.get("reason", "")), outputs=meta.get("outputs", {}), run_id=str(meta.get("run_id", "") or ""),
    )


def _int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or value < 0:
        raise ValueError(f"{name} = {value!r} is not a count")
    return int(value)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
