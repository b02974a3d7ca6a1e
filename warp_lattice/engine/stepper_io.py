"""What the stepper takes and gives: one world's initial state (:class:`WorldSpec`), an iteration's numbers per world
(:class:`WorldStats`), and what a checkpoint keeps of a one-world stepper (:class:`StepperRecord`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from warp_lattice.engine.iteration import IterationStats, StepConstants
from warp_lattice.errors import CapacityError, ParamError
from warp_lattice.scene.envelope import Envelope


@dataclass(frozen=True)
class WorldSpec:
    """One world: its initial positions and what its iteration uses."""

    positions: np.ndarray
    """(n, 3) initial positions, scene units (only their count, where the stepper is given a state)."""
    envelope: Envelope
    constants: StepConstants
    valence_band: tuple[int, int] = (3, 12)


@dataclass(frozen=True)
class WorldStats:
    """What one iteration reports, per world: (B,) arrays."""

    springs: np.ndarray
    """int64, springs (half the valence sum)."""
    min_valence: np.ndarray
    max_valence: np.ndarray
    below: np.ndarray
    above: np.ndarray
    max_speed: np.ndarray
    """float64, the largest |v| of the world's move, scene units per iteration."""
    moving: np.ndarray
    """int32, nodes that moved at the world's rest speed or faster (0 where not counted)."""

    def of(self, w: int, band: tuple[int, int]) -> IterationStats:
        """World ``w``'s numbers as one lattice's :class:`~warp_lattice.engine.iteration.IterationStats`."""
        return IterationStats(int(self.springs[w]), int(self.min_valence[w]), int(self.max_valence[w]),
                              float(self.max_speed[w]), int(self.below[w]), int(self.above[w]), band,
                              int(self.moving[w]))


@dataclass
class StepperRecord:
    """What a checkpoint keeps of a one-world stepper beside the device arrays: the candidate list's validity and
    the motion it was last judged on, the counters, and the last iteration's numbers. Its plain form keeps the keys
    checkpoints have always had."""

    list_builds: int = 0
    reorders: int = 0
    threshold: float = 0.0
    """D of the last iteration, scene units."""
    list_valid: bool = False
    list_threshold: float = 0.0
    """D the candidate list was built at."""
    list_skin: float = 0.0
    drift: float = 0.0
    """The largest drift of a temporary position since the list's build, last measured."""
    speeds: tuple[float, float] = (0.0, 0.0)
    """The largest move of the last iteration and of the one before."""
    last: dict = field(default_factory=dict)
    """The last iteration's :class:`IterationStats` as a dict (empty before the first)."""

    def to_plain(self) -> dict:
        plain = {"list_builds": self.list_builds, "reorders": self.reorders, "threshold": self.threshold,
                 "_list_valid": self.list_valid, "_list_threshold": self.list_threshold,
                 "_list_skin": self.list_skin, "_drift": self.drift, "_speeds": list(self.speeds)}
        if self.last:
            plain["last"] = dict(self.last)
        return plain

    @classmethod
    def of(cls, stepper) -> StepperRecord:
        """What a checkpoint keeps of a one-world :class:`~warp_lattice.engine.stepper.Stepper`."""
        if stepper.b != 1:
            raise ParamError("checkpoints hold one run: this stepper has several worlds")
        last = asdict(stepper.last_one) if stepper.last_one is not None else {}
        if last:
            last["band"] = list(last["band"])
        c = stepper.lists
        return cls(c.builds, c.reorders, float(stepper.threshold[0]), bool(c.valid[0]), float(c.threshold[0]),
                   float(c.skin[0]), float(c.drift[0]), (float(c.speeds[0][0]), float(c.speeds[1][0])), last)

    def restore_into(self, stepper) -> None:
        """Continue ``stepper`` (one world, its device arrays already restored into its state) from this record."""
        c = stepper.lists
        c.builds, c.reorders = self.list_builds, self.reorders
        stepper.threshold[0] = self.threshold
        c.valid[0] = self.list_valid
        c.threshold[0] = self.list_threshold
        c.skin[0] = self.list_skin
        c.drift[0] = self.drift
        c.speeds = (np.array([self.speeds[0]]), np.array([self.speeds[1]]))
        if self.last:
            d = self.last
            stepper.last_one = IterationStats(int(d["springs"]), int(d["min_valence"]), int(d["max_valence"]),
                                              float(d["max_speed"]), int(d.get("below", 0)), int(d.get("above", 0)),
                                              tuple(d.get("band", stepper.bands[0])), int(d.get("moving", 0)))

    @classmethod
    def from_plain(cls, plain: dict) -> StepperRecord:
        speeds = plain.get("_speeds", (0.0, 0.0))
        return cls(int(plain.get("list_builds", 0)), int(plain.get("reorders", 0)), float(plain.get("threshold", 0.0)),
                   bool(plain.get("_list_valid", False)), float(plain.get("_list_threshold", 0.0)),
                   float(plain.get("_list_skin", 0.0)), float(plain.get("_drift", 0.0)),
                   (float(speeds[0]), float(speeds[1])),
                   dict(plain["last"]) if isinstance(plain.get("last"), dict) else {})


def _valence_overflow(nodes: int) -> CapacityError:
    """The one-line error of a world whose int32 valence sum wrapped (``nodes``: the batch's nodes in all)."""
    return CapacityError(f"a world's valence sum overflowed its int32 counter ({nodes:,} nodes)")
