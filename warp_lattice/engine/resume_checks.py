"""Whether a checkpoint can be resumed by this run: its arrays fit the fresh state (:func:`check_shapes`) and it was
written by a run of this scene with these parameters and this envelope (:func:`check_resumable`), with the rules
for parameters that came later (:data:`NEWER_DEFAULTS`, :data:`OLDER_BEHAVIOUR`) or act after the loop
(:data:`AFTER_THE_LOOP`). The file itself: :mod:`warp_lattice.engine.checkpoint`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warp_lattice.engine.checkpoint import Checkpoint, envelope_digest
from warp_lattice.errors import CheckpointError

RESUMABLE_CHANGES = ("simulation.max_iterations", "output.every")
"""Parameters a resumed run may change; every other one must equal the checkpoint's."""
AFTER_THE_LOOP = ("structure", "fill.keep_before")
"""Sections and parameters that act only once the iterations are over (the bracing, the lattice a run ends with): a
checkpoint may predate them or differ."""
NEWER_DEFAULTS = ("controller.pace", "controller.spacing_l0_step", "controller.spacing_v_eps",
                  "controller.spacing_pad_step", "controller.spacing_pad_stroke", "controller.still_fraction",
                  "controller.still_fraction_between", "controller.let_be_holds_l0",
                  "controller.relax_l0_over", "controller.refill_settled_check",
                  "controller.refill_settled_check_last")
"""Parameters whose default is the behaviour from before they existed: a checkpoint that predates one resumes
exactly while this run keeps it at its default."""
OLDER_BEHAVIOUR = {"controller.jam_let_be_level": 0, "controller.grow_refill_cap": 0,
                   "controller.refill_past_band": False, "simulation.strut_fade": 1.0}
"""Parameters whose default changed the behaviour when they came: a checkpoint that predates one resumes exactly
where this run sets it to the value given here (the behaviour the checkpoint was written with)."""


def check_shapes(ckpt: Checkpoint, state, where: str = "the checkpoint") -> None:
    """Every saved array has the dtype and the shape of the fresh state's (N nodes; a grown spring buffer or
    candidate list may be longer), the slot order is a permutation of the nodes and every node index lies in
    0..N-1, positions and velocities are finite; the states' arrays too. Raises :class:`CheckpointError` before
    any array reaches a kernel (an index out of range would be read out of bounds there)."""
    import warp as wp

    n = int(state.n)
    if ckpt.nodes != n:
        raise CheckpointError(f"{where} is of {ckpt.nodes} nodes, this run has {n}")
    for name, current in vars(state).items():
        if not isinstance(current, wp.array):
            continue
        if name not in ckpt.state_arrays:
            raise CheckpointError(f"{where} lacks the array {name!r}")
        data, like = ckpt.state_arrays[name], current.numpy()
        if data.dtype != like.dtype:
            raise CheckpointError(f"{where}: array {name!r} is {data.dtype}, the state's is {like.dtype}")
        if name == "candidates" and data.ndim == 1:  # the flat layout of older checkpoints
            ok = data.size % n == 0 or data.size == 1
        elif name in ("candidates", "cut"):  # (slots, N) once built (cut: where the envelope needs the strut
            # test), (1, 1) before
            ok = data.ndim == 2 and (data.shape == (1, 1) or data.shape[1] == n)
        elif name in _GROWABLE:
            ok = data.ndim == like.ndim and data.shape[1:] == like.shape[1:] and data.shape[0] >= 1
        else:
            ok = data.shape == like.shape
        if not ok:
            raise CheckpointError(f"{where}: array {name!r} has shape {data.shape}, a run of {n} nodes needs "
                                  f"{like.shape}")
    ids = ckpt.state_arrays["ids"]
    if not np.array_equal(np.sort(ids), np.arange(n)):
        raise CheckpointError(f"{where}: the slot order 'ids' is not a permutation of the {n} nodes")
    for name in ("candidates",):
        idx = ckpt.state_arrays.get(name)
        if idx is not None and idx.size and (idx.min() < -1 or idx.max() >= n):
            raise CheckpointError(f"{where}: array {name!r} holds node indices outside 0..{n - 1}")
    count = ckpt.state_arrays.get("candidate_count")
    if count is not None and count.size and count.min() < 0:
        raise CheckpointError(f"{where}: array 'candidate_count' holds negative counts")
    for name in ("x", "v"):
        if not np.isfinite(ckpt.state_arrays[name]).all():
            raise CheckpointError(f"{where}: array {name!r} holds non-finite values")
    for name, snap in ckpt.snapshots.items():
        pos, edges = np.asarray(snap["positions"]), np.asarray(snap["edges"])
        if pos.shape != (n, 3) or edges.ndim != 2 or edges.shape[1:] != (2,) or (edges.size and (
                edges.min() < 0 or edges.max() >= n)) or not np.isfinite(pos).all():
            raise CheckpointError(f"{where}: its state {name!r} is not a lattice of {n} nodes")


_GROWABLE = ("edges", "candidates")
"""State arrays that grow during a run (the spring buffer, the Verlet candidate list): their length may differ."""


def check_resumable(ckpt: Checkpoint, scene, path: str | Path = "") -> None:
    """Raise :class:`CheckpointError` unless ``ckpt`` was written by a run of this scene with these parameters
    (only those in ``RESUMABLE_CHANGES`` may differ) and this envelope."""
    where = f"checkpoint {str(path)!r}" if path else "the checkpoint"
    ours = scene.params.to_dict()
    for section, values in ckpt.params.items():
        if section in AFTER_THE_LOOP:
            continue
        for key, saved in values.items():
            name = f"{section}.{key}"
            current = ours.get(section, {}).get(key, saved)
            if name not in RESUMABLE_CHANGES and name not in AFTER_THE_LOOP and current != saved:
                raise CheckpointError(f"{where} was written with {name} = {saved!r}, this run has {current!r}: "
                                      "resume with the parameters of the run that wrote it (--set "
                                      f"{name}={json.dumps(saved)})")
    defaults = type(scene.params)().to_dict()
    for section, values in ours.items():
        if section in AFTER_THE_LOOP:
            continue
        for key, value in values.items():
            name = f"{section}.{key}"
            if key in ckpt.params.get(section, {}) or name in RESUMABLE_CHANGES or name in AFTER_THE_LOOP:
                continue
            if name in NEWER_DEFAULTS and value == defaults[section][key]:
                continue
            if name in OLDER_BEHAVIOUR and value == OLDER_BEHAVIOUR[name]:
                continue
            hint = (f" unless this run sets it to the behaviour it was written with (--set {name}="
                    f"{json.dumps(OLDER_BEHAVIOUR[name])})" if name in OLDER_BEHAVIOUR else "")
            raise CheckpointError(f"{where} predates the parameter {name}: it cannot be resumed exactly{hint}")
    if ckpt.envelope_digest != envelope_digest(scene.envelope):
        raise CheckpointError(f"{where} was written for another envelope (scene {ckpt.scene!r}); this run's envelope "
                              "differs")
    from warp_lattice.engine.controller import Phase

    try:
        phase = Phase(ckpt.controller.get("phase"))
    except ValueError:
        raise CheckpointError(f"{where} holds an unknown phase {ckpt.controller.get('phase')!r}") from None
    if phase is Phase.DONE:
        raise CheckpointError(f"{where} is of a finished run (iteration {ckpt.iteration}): nothing to resume")
    from warp_lattice.scene.run_length import iteration_limit

    limit = iteration_limit(scene)
    if ckpt.iteration >= limit:
        raise CheckpointError(f"{where} is at iteration {ckpt.iteration:,}, this run's limit is {limit:,}: give a "
                              f"larger --max-iterations (simulation.max_iterations) to go on")
    if not isinstance(ckpt.controller.get("draws"), int) or not isinstance(ckpt.controller.get("key"), int):
        raise CheckpointError(f"{where} lacks the controller's draw counter")
    n = scene.params.simulation.nodes
    x = ckpt.state_arrays.get("x")
    if ckpt.nodes != n or x is None or x.shape != (n, 3):
        raise CheckpointError(f"{where} holds positions of shape {None if x is None else x.shape} for "
                              f"{ckpt.nodes} nodes; this run has {n} nodes")
