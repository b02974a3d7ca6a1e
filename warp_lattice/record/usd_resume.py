"""Continue the USD of an interrupted run when it is resumed (``warp-lattice run ... --resume FILE --out SAME.usda``).

:class:`AppendingUsdRecorder` is a :class:`~warp_lattice.record.usd.UsdRecorder` that, before
its first sample, copies from the existing file (composed with its clips, if the interrupted run
never reached its end) the time samples of the iterations in the checkpoint's log (later ones,
written after the checkpoint by the run that was interrupted, and its closing off-schedule sample
are dropped: the resumed run writes its own), then appends from the next time code on. The result
holds every sample an uninterrupted run would: the USD is saved before every checkpoint is
written, so after SIGINT/SIGTERM or a hard kill the file is never behind the checkpoint (only a
save that failed, a full disk, leaves a gap: a warning names it). The file's metadata
(``warp_lattice:resumed_from``) and the report say that the run was resumed; the states
(``/Lattice/States``) come from the checkpoint. If the file cannot be read as a warp_lattice USD, a
warning says so and the samples start at the resume point. :func:`usd_run_id` reads the run
identity a file records, so that a resume can refuse a file that another run has written since.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from warp_lattice.record.usd import UsdRecorder

_TIME_SAMPLED_PRIMS = ("/Lattice", "/Lattice/Nodes", "/Lattice/Struts")


class AppendingUsdRecorder(UsdRecorder):
    """A USD recorder that keeps the samples of the run it resumes: those of ``iterations`` (the checkpoint's log)."""

    def __init__(self, path: str | Path, iterations, resume_iteration: int | None = None, **kwargs):
        super().__init__(path, **kwargs)
        self.iterations = {int(i) for i in iterations}
        self.resume_iteration = max(self.iterations, default=0) if resume_iteration is None else resume_iteration
        self.kept_samples = 0
        """Time samples carried over from the existing file."""
        self.missing: list[int] = []
        """Iterations of the checkpoint's log that the existing file lacks (a save that failed before)."""

    @classmethod
    def for_checkpoint(cls, path: str | Path, checkpoint, **kwargs) -> AppendingUsdRecorder:
        """The recorder that continues ``path`` for a run resumed from ``checkpoint``."""
        return cls(path, [row["iteration"] for row in checkpoint.log], resume_iteration=checkpoint.iteration,
                   **kwargs)

    def begin(self, scene, result) -> None:
        old = self._open_existing()
        super().begin(scene, result)
        if old is not None:
            data = old.GetRootLayer().customLayerData
            self.resumed_from = [int(i) for i in data.get("warp_lattice:resumed_from", [])]
            self._stale_clips = _clip_folders(old, self.path)
            self.kept_samples = self._copy_samples(old)
            if self.kept_samples:  # toward the budget: the file so far (an upper bound of what is kept of it)
                self.bytes_planned += float(self.path.stat().st_size)
        self.resumed_from.append(int(self.resume_iteration))
        if self.missing:
            warnings.warn(f"{str(self.path)!r} lacks the samples of {len(self.missing)} iterations before the "
                          f"checkpoint (from {self.missing[0]:,} to {self.missing[-1]:,}: a save of the interrupted "
                          "run failed); the resumed file goes on without them", stacklevel=3)

    def _open_existing(self):
        from pxr import Usd

        try:
            stage = Usd.Stage.Open(str(self.path))
        except Exception as exc:  # pxr raises Tf errors of its own kinds
            from warp_lattice.files import os_error_line

            warnings.warn(f"cannot continue {str(self.path)!r} ({os_error_line(exc)}); it is rewritten from "
                          f"iteration {self.resume_iteration} on", stacklevel=3)
            return None
        prim = stage.GetPrimAtPath("/Lattice") if stage else None
        if not prim or not prim.GetAttribute("warp_lattice:iteration"):
            warnings.warn(f"{str(self.path)!r} is not a warp_lattice USD; it is rewritten from iteration "
                          f"{self.resume_iteration} on", stacklevel=3)
            return None
        return stage

    def _copy_samples(self, old) -> int:
        """Copy, layer by layer (the file's own, then each of its clips: exactly the samples written, none that
        composition would add at a clip's edge), the samples of the checkpoint's iterations, renumbered from 0."""
        from pxr import Sdf

        layers = _sample_layers(old)
        key = "/Lattice.warp_lattice:iteration"
        iteration_at = {t: int(layer.QueryTimeSample(key, t)) for layer in layers
                        for t in layer.ListTimeSamplesForPath(key)}
        keep = sorted(t for t, i in iteration_at.items() if i in self.iterations)
        have = {iteration_at[t] for t in keep}
        self.missing = sorted(i for i in self.iterations if i > max(have, default=-1))  # a tail the file lacks
        renumber = {t: float(k) for k, t in enumerate(keep)}
        dst = self.timeline_stage.GetRootLayer()
        for layer in layers:
            for prim_path in _TIME_SAMPLED_PRIMS:
                spec = layer.GetPrimAtPath(prim_path)
                if not spec:
                    continue
                target_prim = Sdf.CreatePrimInLayer(dst, prim_path)
                for attr in spec.attributes:
                    times = [t for t in layer.ListTimeSamplesForPath(attr.path) if t in renumber]
                    if not times:
                        continue
                    target = dst.GetAttributeAtPath(target_prim.path.AppendProperty(attr.name))
                    if not target:
                        target = Sdf.AttributeSpec(target_prim, attr.name, attr.typeName, attr.variability,
                                                   declaresCustom=attr.custom)  # as declared: custom stays custom
                    for t in times:
                        dst.SetTimeSample(target.path, renumber[t], layer.QueryTimeSample(attr.path, t))
        self._iterations = [iteration_at[t] for t in keep]
        self.frame = len(keep)
        if keep:
            self._save()
        return len(keep)


def _sample_layers(stage) -> list:
    """The layers that hold a warp_lattice USD's time samples: its own and those of its clips (a run that never
    reached its end)."""
    import os

    from pxr import Sdf, Usd

    root = stage.GetRootLayer()
    layers = [root]
    prim = stage.GetPrimAtPath("/Lattice")
    base = os.path.dirname(root.realPath or "")
    for asset in Usd.ClipsAPI(prim).GetClipAssetPaths() if prim else []:
        found = asset.resolvedPath or os.path.normpath(os.path.join(base, asset.path))
        layer = Sdf.Layer.FindOrOpen(found) if os.path.isfile(found) else None
        if layer is not None:
            layers.append(layer)
    return layers


def _clip_folders(stage, path: Path) -> list[Path]:
    """The clip folders (``.NAME.RUN.clips`` beside ``path``) that the file at ``path`` lists."""
    from pxr import Usd

    prim = stage.GetPrimAtPath("/Lattice")
    folders = []
    for asset in Usd.ClipsAPI(prim).GetClipAssetPaths() if prim else []:
        parts = Path(asset.path).parts
        name = parts[1] if len(parts) > 1 and parts[0] == "." else parts[0] if parts else ""
        if name.startswith(".") and name.endswith(".clips"):
            folders.append(path.parent / name)
    return sorted(set(folders))


def usd_run_id(path: str | Path) -> str | None:
    """The run identity a warp_lattice USD records (``customLayerData``), "" if it records none, None if the file
    cannot be read as USD."""
    from pxr import Sdf

    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(path), metadataOnly=True)
    except Exception:
        return None
    if layer is None:
        return None
    return str(layer.customLayerData.get("warp_lattice:run_id", ""))
