"""Continue the USD of an interrupted run when it is resumed (``warp-lattice run ... --resume FILE --out SAME.usda``).

:class:`AppendingUsdRecorder` is a :class:`~warp_lattice.record.usd.UsdRecorder` that, before
its first sample, copies from the existing file the time samples of the iterations in the
checkpoint's log (later ones, written after the checkpoint by the run that was interrupted, and
its closing off-schedule sample are dropped: the resumed run writes its own), then appends from
the next time code on. The result reads as one uninterrupted run. The states (``/Lattice/States``) come
from the checkpoint. Samples that the interrupted run never saved to disk are missing: after
SIGINT/SIGTERM there are none (the USD is saved at the end); after a hard kill, those since its
last save (every 25 samples, at each state, and at a checkpoint at most once a minute). If the
file cannot be read as a warp_lattice USD, a warning says so and the samples start at the resume
point.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from .record.usd import UsdRecorder

_TIME_SAMPLED_PRIMS = ("/Lattice", "/Lattice/Nodes", "/Lattice/Struts")
_METADATA = ("interpolation", "elementSize")


class AppendingUsdRecorder(UsdRecorder):
    """A USD recorder that keeps the samples of the run it resumes: those of ``iterations`` (the checkpoint's log)."""

    def __init__(self, path: str | Path, iterations, **kwargs):
        super().__init__(path, **kwargs)
        self.iterations = {int(i) for i in iterations}
        self.resume_iteration = max(self.iterations, default=0)
        self.kept = 0
        """Time samples carried over from the existing file."""

    @classmethod
    def for_checkpoint(cls, path: str | Path, checkpoint, **kwargs) -> AppendingUsdRecorder:
        """The recorder that continues ``path`` for a run resumed from ``checkpoint``."""
        return cls(path, [row["iteration"] for row in checkpoint.log], **kwargs)

    def begin(self, scene, result) -> None:
        old = self._open_existing()
        super().begin(scene, result)
        if old is not None:
            self.kept = self._copy_samples(old)
            if self.kept:  # toward the budget: the file so far (an upper bound of what is kept of it)
                self.bytes_planned += float(self.path.stat().st_size)

    def _open_existing(self):
        from pxr import Usd

        try:
            stage = Usd.Stage.Open(str(self.path))
        except Exception as exc:  # pxr raises Tf errors of its own kinds
            warnings.warn(f"cannot continue {str(self.path)!r} ({exc}); it is rewritten from iteration "
                          f"{self.resume_iteration} on", stacklevel=3)
            return None
        prim = stage.GetPrimAtPath("/Lattice") if stage else None
        if not prim or not prim.GetAttribute("warp_lattice:iteration"):
            warnings.warn(f"{str(self.path)!r} is not a warp_lattice USD; it is rewritten from iteration "
                          f"{self.resume_iteration} on", stacklevel=3)
            return None
        return stage

    def _copy_samples(self, old) -> int:
        iteration = old.GetPrimAtPath("/Lattice").GetAttribute("warp_lattice:iteration")
        keep = sorted(t for t in iteration.GetTimeSamples() if iteration.Get(t) in self.iterations)
        wanted = set(keep)
        for path in _TIME_SAMPLED_PRIMS:
            src, dst = old.GetPrimAtPath(path), self.out.stage.GetPrimAtPath(path)
            if not src or not dst:
                continue
            for attr in src.GetAttributes():
                times = [t for t in attr.GetTimeSamples() if t in wanted]
                if not times:
                    continue
                target = dst.GetAttribute(attr.GetName())
                if not target:
                    target = dst.CreateAttribute(attr.GetName(), attr.GetTypeName())
                for key in _METADATA:
                    if attr.HasAuthoredMetadata(key):
                        target.SetMetadata(key, attr.GetMetadata(key))
                for t in times:
                    target.Set(attr.Get(t), t)
        if keep:
            self.frame = int(keep[-1]) + 1
            self.out.stage.SetEndTimeCode(keep[-1])
            self.out.save()
        return len(keep)
