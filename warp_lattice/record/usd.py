"""USD output: the lattice as time samples, plus the envelope and the before/after states.

Layout (defaultPrim ``/Lattice``, Z up, integer time codes, one per sample)::

    /Lattice                      Xform; warp_lattice:iteration, warp_lattice:l0, warp_lattice:phase time-sampled
    /Lattice/Looks/Lattice        Material: UsdPreviewSurface whose diffuseColor reads the primvar displayColor
    /Lattice/Looks/Envelope       Material: UsdPreviewSurface, pale blue, opacity 0.15
    /Lattice/Envelope             Mesh (static), purpose "guide": shown only where guides are (not in renders)
    /Lattice/Nodes                Points: points, primvars:valence (time-sampled); ids, one constant width, a
                                  constant displayColor (static)
    /Lattice/Struts               BasisCurves linear: 2 points per strut, per-strut displayColor,
                                  warp_lattice:nodeIndices int2[] (time-sampled); one constant width (static)
    /Lattice/States               Scope, invisible: present, drawn only when made visible
    /Lattice/States/before_compression/{Nodes,Struts}   static snapshots
    /Lattice/States/after_compression/{Nodes,Struts}

Nodes and struts are bound to ``Looks/Lattice``, so a renderer (Storm in usdview, Karma, Omniverse RTX) shows the
struts in their colours; Blender (4.2-5.0) imports bound materials onto meshes only: ``blender_import.py`` beside
this package assigns it there. A sample costs about :func:`sample_bytes` bytes (see ``usd_size``).

pxr is imported only when a USD file is written (here and in :mod:`warp_lattice.record.usd_stage`).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from warp_lattice.engine.result import Recorder, Result, Snapshot
from warp_lattice.errors import OutputError
from warp_lattice.record.usd_stage import (  # noqa: F401  (imported from here)
    FALLBACK_COLOR,
    NODE_COLOR,
    LatticeStage,
    deviation_colors,
    export_layer,
    write_lattice_usd,
)

USD_SUFFIXES = (".usda", ".usdc", ".usd")


class UsdRecorder(Recorder):
    """Writes a USD stage (``.usda`` text or ``.usdc``/``.usd`` binary) of a run, appending as it goes.

    The static part (the envelope, the materials, the states) is kept in one in-memory layer and the time samples
    in another. On the way (every ``save_every`` samples, at most once every ``save_seconds``; at every state and
    whenever :meth:`save` is called, at each checkpoint) the samples since the last save are written to a new
    *value clip* (``.NAME.RUN.clips/NNNNN.usdc`` beside the file) and the file itself is rewritten as the static
    part and the list of clips: each save costs the new samples and the static part, never the samples already on
    disk, so the cost of the whole timeline is linear in its samples (``--every 1`` works). The file is valid at
    every moment (a reader composes the clips); at the end it is written once as one self-contained layer (the
    clips flattened into it) and the clips are removed. The layer's ``customLayerData`` says
    ``warp_lattice:run_id``, ``warp_lattice:complete`` (false until that end), ``warp_lattice:saved_iteration``
    (the iteration of its last sample) and ``warp_lattice:resumed_from`` (the checkpoints a resumed run went on
    from).

    A save that fails (a full disk, a folder that became read-only) is noted in :attr:`failure` with one warning:
    the run goes on, the file on disk stays the last good save, and the next save tries again with everything
    since then.

    What it keeps of the run's samples: every ``stride``-th (1: all), and the last one always (the final
    lattice); with ``timeline`` off, only the last one (with the envelope and the two states: for huge runs).
    ``budget`` (bytes, None: no limit) caps the timeline: once the samples written (as :func:`sample_bytes`
    counts them) would pass it, the later ones are skipped with one warning, and the last one is still written.
    """

    def __init__(self, path: str | Path, frames_per_second: float = 24.0, save_every: int = 25, *, stride: int = 1,
                 budget: float | None = None, timeline: bool = True, save_seconds: float = 1.0):
        if stride < 1:
            raise ValueError(f"stride = {stride} must be at least 1")
        self.path = Path(path)
        self.fps = frames_per_second
        self.save_every, self.save_seconds = save_every, save_seconds
        self.stride, self.budget, self.timeline = stride, budget, timeline
        self.frame = 0
        self.received = 0
        """Samples the run gave (written or not)."""
        self.bytes_planned = 0.0
        """What the samples written so far cost, by :func:`~warp_lattice.record.usd_size.sample_bytes`."""
        self.pending: Snapshot | None = None
        """The last sample given and not written (written at the end: the final lattice is always in the file)."""
        self.budget_hit_at: int | None = None
        """The iteration whose sample would have passed ``budget`` (None: it was never reached)."""
        self.run_id = ""
        self.resumed_from: list[int] = []
        """The iterations a resumed run went on from (its checkpoints), oldest first."""
        self.failure: dict | None = None
        """The first failed save: {path, error, iteration, saved_iteration} (None: every save succeeded)."""
        self.failures = 0
        self.saved_iteration: int | None = None
        """The iteration of the last sample in the file on disk (None: nothing saved yet)."""
        self.complete = False
        """The file on disk is the whole run in one layer (the end was written)."""
        self.kept_state = ""
        """Failure mode 10: the state the final lattice is ("before_compression"), written to the layer's data."""
        self._iterations: list[int] = []
        self._chunks: list[tuple[str, int, int]] = []
        self._flushed = 0
        self._last_save = 0.0
        self._stale_clips: list[Path] = []

    def begin(self, scene, result: Result) -> None:
        from pxr import Usd, UsdGeom

        doc = f"warp_lattice: scene {scene.name}, {result.nodes} nodes, seed {result.seed}"
        if self.stride > 1 or not self.timeline:
            doc += (f"; every {self.stride}th sample and the last" if self.timeline else
                    "; the final lattice only (no timeline)")
        self.run_id = getattr(result, "run_id", "") or self.run_id
        self.out = out = LatticeStage(self.path, scene.params.envelope.meters_per_unit, result.scale.spacing, doc,
                                      self.fps)
        for name, type_name in (("iteration", "Int"), ("l0", "Double"), ("phase", "String")):
            out.attribute(out.root, f"warp_lattice:{name}", type_name)  # declared; the values are time samples
        out.write_envelope(scene.envelope)
        nodes, struts = out.define_lattice("/Lattice", result.nodes)
        # every time-sampled attribute is declared here (clips give values, never attributes), without a value
        UsdGeom.PrimvarsAPI(nodes).CreatePrimvar("valence", out._Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
        out.attribute(struts.GetPrim(), "warp_lattice:nodeIndices", "Int2Array")
        self.timeline_stage = ts = Usd.Stage.CreateInMemory()
        root = UsdGeom.Xform.Define(ts, "/Lattice").GetPrim()
        self.iteration_attr = out.attribute(root, "warp_lattice:iteration", "Int")
        self.l0_attr = out.attribute(root, "warp_lattice:l0", "Double")
        self.phase_attr = out.attribute(root, "warp_lattice:phase", "String")
        self.nodes = UsdGeom.Points.Define(ts, "/Lattice/Nodes")
        self.nodes.CreateIdsAttr()
        self.struts = UsdGeom.BasisCurves.Define(ts, "/Lattice/Struts")
        self.struts.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
        self._clips_dir = self._clips_folder()
        for name, snap in result.states.items():  # states reached before begin (resume)
            self._author_state(name, snap)

    @property
    def stage(self):
        """The static part (the envelope, the materials, the states); the samples are in ``timeline_stage``."""
        return self.out.stage

    @property
    def samples_written(self) -> int:
        return self.frame

    def _clips_folder(self) -> Path:
        from warp_lattice.files import name_max

        tail = f".{(self.run_id or 'run')[:12]}.clips"
        stem = self.path.name
        while len(os.fsencode(f".{stem}{tail}")) > name_max(self.path.parent if str(self.path.parent) else "."):
            stem = stem[:-1]
        return self.path.with_name(f".{stem}{tail}")

    def _cost(self, snapshot: Snapshot) -> float:
        from warp_lattice.record.usd_size import sample_bytes

        return sample_bytes(snapshot.lattice.n_nodes, snapshot.lattice.n_edges, self.path.suffix)

    def sample(self, snapshot: Snapshot) -> None:
        self.received += 1
        keep = self.timeline and (self.received - 1) % self.stride == 0
        if keep and self.budget is not None:
            cost = self._cost(snapshot)
            if self.bytes_planned + 4 * cost > self.budget:  # room for this one, the two states and the last
                keep = False
                if self.budget_hit_at is None:
                    self.budget_hit_at = snapshot.iteration
                    from warp_lattice.record.usd_size import human

                    warnings.warn(f"USD {str(self.path)!r}: the {human(self.budget)} budget is reached at iteration "
                                  f"{snapshot.iteration:,} ({self.frame:,} samples); later samples are skipped, the "
                                  "states and the last sample are still written (--usd-budget, --every to change)",
                                  stacklevel=2)
        if not keep:
            self.pending = snapshot
            return
        self._write_sample(snapshot)

    def _write_sample(self, snapshot: Snapshot) -> None:
        import time

        self.pending = None
        t = float(self.frame)
        self.out.write_lattice(self.nodes, self.struts, snapshot.lattice, t)
        self.iteration_attr.Set(int(snapshot.iteration), t)
        self.l0_attr.Set(float(snapshot.l0), t)
        self.phase_attr.Set(snapshot.phase, t)
        self._iterations.append(int(snapshot.iteration))
        self.bytes_planned += self._cost(snapshot)
        self.frame += 1
        if self.frame - self._flushed >= self.save_every and time.monotonic() - self._last_save >= self.save_seconds:
            self._save()

    def _author_state(self, name: str, snapshot: Snapshot) -> None:
        out = self.out
        out.states_scope()
        path = f"/Lattice/States/{name}"
        xf = out._UsdGeom.Xform.Define(out.stage, path).GetPrim()
        out.attribute(xf, "warp_lattice:iteration", "Int").Set(snapshot.iteration)
        out.attribute(xf, "warp_lattice:l0", "Double").Set(snapshot.l0)
        nodes, struts = out.define_lattice(path, snapshot.lattice.n_nodes)
        out.write_lattice(nodes, struts, snapshot.lattice)
        self.bytes_planned += self._cost(snapshot)

    def state(self, name: str, snapshot: Snapshot) -> None:
        self._author_state(name, snapshot)
        self._save()

    @property
    def wants_lattices(self) -> bool:
        """With the timeline off only the last sample is written: that one is the run's final lattice."""
        return self.timeline

    def end(self, result: Result) -> None:
        self.kept_state = (result.kept or {}).get("state", "")
        if self.pending is not None:  # the final lattice, skipped by the stride, the budget or --states-only
            last = self.pending
            if last.lattice is None:  # a sample measured on the device: the run's final is that one, read back
                last = result.final
            self._write_sample(last)
        if not self._save(final=True) and self.saved_iteration is None:  # no file lists the clips: they go
            import shutil

            shutil.rmtree(self._clips_dir, ignore_errors=True)

    def save(self) -> None:
        """Bring the file on disk up to the last sample (a checkpoint calls it: the USD is never behind one)."""
        self._save()

    # --- the files -------------------------------------------------------------------------------------------------

    def _metadata(self, layer, complete: bool) -> None:
        data = dict(layer.customLayerData)
        data.update({"warp_lattice:run_id": self.run_id, "warp_lattice:complete": complete,
                     "warp_lattice:samples": self.frame,
                     "warp_lattice:saved_iteration": self._iterations[-1] if self._iterations else -1})
        if self.kept_state:  # the last time sample is the lattice before the compressions (failure mode 10)
            data["warp_lattice:kept"] = self.kept_state
        if self.resumed_from:
            from pxr import Vt

            data["warp_lattice:resumed_from"] = Vt.IntArray([int(i) for i in self.resumed_from])
        layer.customLayerData = data
        end = max(self.frame - 1, 0)
        layer.endTimeCode = float(end)

    def _save(self, final: bool = False) -> bool:
        """Write the file (``final``: the whole run as one layer, else the new samples as a clip and the file that
        lists the clips; a final write that fails falls back to that smaller one). A failure is noted, warned about
        once, and leaves the last good file."""
        import time

        self._last_save = time.monotonic()
        error = None
        if final:
            try:
                self._write_final()
                self._saved()
                return True
            except (OSError, OutputError) as exc:
                error = exc
        try:
            self._write_clipped()
            self._saved()
        except (OSError, OutputError) as exc:
            error = error or exc
        if error is None:
            return True
        self._note(error)
        return False

    def _saved(self) -> None:
        self.saved_iteration = self._iterations[-1] if self._iterations else self.saved_iteration
        if self.failure is not None:
            self.failure["saved_iteration"] = self.saved_iteration

    def _note(self, exc: BaseException) -> None:
        from warp_lattice.files import os_error_words

        self.failures += 1
        if self.failure is not None:
            return
        iteration = self._iterations[-1] if self._iterations else None
        error = str(exc) if isinstance(exc, OutputError) else os_error_words(exc)
        self.failure = {"path": str(self.path), "error": error, "iteration": iteration,
                        "saved_iteration": self.saved_iteration,
                        "message": f"USD {str(self.path)!r} could not be written"
                                   + (f" at iteration {iteration:,}" if iteration is not None else "") + f": {error}"}
        warnings.warn(f"{self.failure['message']} ({self.kept()}); the run goes on, later saves try again",
                      stacklevel=4)

    def kept(self) -> str:
        """What the file on disk holds, in words (for a failure's message)."""
        if self.saved_iteration is None:
            return "no save of this run is on disk"
        if self.complete:
            return f"{str(self.path)!r} holds the whole run"
        return (f"{str(self.path)!r} holds the save of iteration {self.saved_iteration:,}"
                + (f", its samples as clips in {self._clips_dir.name!r}" if self._chunks else ""))

    def _write_clipped(self) -> None:
        from pxr import Gf, Sdf, Vt

        if self.frame > self._flushed:  # the new samples, as one more clip
            first, last = self._flushed, self.frame - 1
            self._clips_dir.mkdir(exist_ok=True)
            name = f"{len(self._chunks):05d}.usdc"
            export_layer(self._chunk(first, last), self._clips_dir / name)
            self._chunks.append((f"./{self._clips_dir.name}/{name}", first, last))
            self._flushed = self.frame
        layer = Sdf.Layer.CreateAnonymous(self.path.suffix)
        layer.TransferContent(self.out.stage.GetRootLayer())
        if self._chunks:
            # the clip set authored on the prim's spec, as Usd.ClipsAPI writes it: composing a stage of this anonymous
            # layer would look for the clips relative to the working folder and warn for each it cannot open
            times = [Gf.Vec2d(t, t) for _, first, last in self._chunks
                     for t in ((first, last) if last > first else (first,))]
            layer.GetPrimAtPath("/Lattice").SetInfo("clips", {"default": {
                "assetPaths": Sdf.AssetPathArray([c[0] for c in self._chunks]), "primPath": "/Lattice",
                "active": Vt.Vec2dArray([Gf.Vec2d(first, k) for k, (_, first, _) in enumerate(self._chunks)]),
                "times": Vt.Vec2dArray(times)}})
        self._metadata(layer, complete=False)
        export_layer(layer, self.path)
        self._drop_stale_clips()

    def _chunk(self, first: int, last: int):
        """A layer with the time samples of frames ``first..last`` (the clip's content)."""
        from pxr import Sdf

        src = self.timeline_stage.GetRootLayer()
        chunk = Sdf.Layer.CreateAnonymous(".usdc")
        times = [float(t) for t in range(first, last + 1)]
        for prim_path in ("/Lattice", "/Lattice/Nodes", "/Lattice/Struts"):
            spec = src.GetPrimAtPath(prim_path)
            if not spec:
                continue
            dst = Sdf.CreatePrimInLayer(chunk, prim_path)
            dst.specifier = Sdf.SpecifierDef
            dst.typeName = spec.typeName
            for attr in spec.attributes:
                held = [t for t in times if src.QueryTimeSample(attr.path, t) is not None]
                if not held:
                    continue
                new = Sdf.AttributeSpec(dst, attr.name, attr.typeName)
                for t in held:
                    chunk.SetTimeSample(new.path, t, src.QueryTimeSample(attr.path, t))
        return chunk

    def _write_final(self) -> None:
        """The whole run as one layer: the static part and every sample, flattened; then the clips go."""
        import shutil

        root = self.out.stage.GetRootLayer()
        root.subLayerPaths.append(self.timeline_stage.GetRootLayer().identifier)
        try:
            from pxr import Usd

            flat = Usd.Stage.Open(root).Flatten(addSourceFileComment=False)
        finally:
            del root.subLayerPaths[-1]
        self._metadata(flat, complete=True)
        export_layer(flat, self.path)
        self.complete = True
        self._stale_clips.append(self._clips_dir)
        self._chunks, self._flushed = [], self.frame
        self._drop_stale_clips()
        for folder in self._stale_clips:
            shutil.rmtree(folder, ignore_errors=True)

    def _drop_stale_clips(self) -> None:
        """Remove the clip folders of the file this run replaced (a resumed run's predecessor), once the file on
        disk no longer lists them."""
        import shutil

        for folder in self._stale_clips:
            if folder != self._clips_dir:
                shutil.rmtree(folder, ignore_errors=True)
        self._stale_clips = [f for f in self._stale_clips if f == self._clips_dir]
