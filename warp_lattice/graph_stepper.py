"""One run's iteration replayed from captured graphs: the :class:`~warp_lattice.iteration.Stepper` interface over
a :class:`~warp_lattice.worlds.WorldsStepper` of one world.

The iteration's inputs (l0, D, k, k_a, pad) go to the device in one copy and its launches are replayed as two
graphs, where the plain Stepper issues each launch and copy from the host. The lattice is bit-identical to the
plain Stepper's (force sums are fixed point; the same list-rebuild and reorder rule), and a checkpoint of either
resumes with the other. Where it pays is measured: on the CPU, where the host's calls are much of a small
run's time, complete runs of 20 / 100 / 240 / 1,000 nodes take 54 / 36 / 29 / 12 % less time (so ``simulate``
uses it there by default); on one H100 (``bench/results/step_v4_h100.json``) it is 15-68 % slower than the plain
Stepper from 1e4 to 1e7 nodes (the host calls are not what bounds an iteration there, and the worlds kernels read
more per node), so CUDA runs launch kernel by kernel unless asked (``graph=True``, ``--graph on``).
"""

from __future__ import annotations

import numpy as np

from .envelope import Envelope
from .iteration import IterationStats, StepConstants
from .state import LatticeState
from .worlds import WorldSpec, WorldsStepper


def graph_supported(force_pass: str, verlet_skin: float) -> bool:
    """Whether a run with this force pass and skin can be stepped from graphs (the Verlet gather pass only)."""
    return force_pass == "gather" and verlet_skin > 0


class GraphStepper:
    """Steps ``state`` (one run) like :class:`~warp_lattice.iteration.Stepper` (gather pass, Verlet list), from
    captured graphs: CUDA graphs on a GPU, Warp's APIC replay on the CPU."""

    force_pass = "gather"

    def __init__(self, state: LatticeState, envelope: Envelope, constants: StepConstants, verlet_skin: float = 0.25,
                 reorder_every: int = 0, valence_band: tuple[int, int] = (3, 12)):
        self.state = state
        self.const = constants
        self.verlet_skin = verlet_skin
        self.reorder_every = reorder_every
        self.valence_band = (int(valence_band[0]), int(valence_band[1]))
        spec = WorldSpec(np.empty((state.n, 3)), envelope, constants, self.valence_band)
        self.worlds = WorldsStepper([spec], state.device, state.edge_capacity, verlet_skin=verlet_skin,
                                    reorder_every=reorder_every, graph=True, state=state)
        self.device = state.device
        self.last = IterationStats(0, 0, 0, 0.0, band=self.valence_band)

    @property
    def list_builds(self) -> int:
        return self.worlds.list_builds

    @property
    def reorders(self) -> int:
        return self.worlds.reorders

    @property
    def graphs(self) -> bool:
        """False once a capture failed and the launches run one by one."""
        return self.worlds.graph

    def step(self, l0: float, pad_height: float, mean_valence: float, inset: float = 0.0) -> IterationStats:
        """One full iteration at rest length ``l0`` with the pad at ``pad_height`` (or the envelope contracted by
        ``inset``)."""
        springs, lo, hi, below, above, speed = self.worlds.step_one(float(l0), float(pad_height),
                                                                   float(mean_valence), float(inset))
        self.last = IterationStats(springs, lo, hi, speed, below, above, self.valence_band)
        return self.last

    def rows(self):
        """The last iteration's reductions as the controller reads them: the worlds stepper's device rows."""
        return self.worlds.stats, self.worlds.motion

    def kick(self, sigma: float, seed: int) -> None:
        """Add a Gaussian velocity (std ``sigma`` per axis) to every node (the plain Stepper's random stream)."""
        self.worlds.kick(np.array([sigma], dtype=np.float32), np.array([seed], dtype=np.int32))

    def invalidate_list(self) -> None:
        self.worlds.invalidate_list()

    def springs_now(self) -> np.ndarray:
        """(E, 2) int32 springs of the current iteration (from its temporary positions), sorted."""
        return self.worlds.springs_now()[0]

    # -- checkpoints: the plain Stepper's keys ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        w = self.worlds
        c = self.const
        values = {"const": {f: getattr(c, f) for f in c.__dataclass_fields__}, "force_pass": self.force_pass,
                  "verlet_skin": self.verlet_skin, "reorder_every": self.reorder_every,
                  "valence_band": list(self.valence_band), "reorders": w.reorders, "list_builds": w.list_builds,
                  "threshold": float(w.threshold[0]),
                  "_list_valid": bool(w._list_valid[0]), "_list_threshold": float(w._list_threshold[0]),
                  "_list_skin": float(w._list_skin[0]), "_drift": float(w._drift[0]),
                  "_speeds": [float(w._speeds[0][0]), float(w._speeds[1][0])]}
        last = self.last
        values["last"] = {"springs": last.springs, "min_valence": last.min_valence, "max_valence": last.max_valence,
                          "max_speed": last.max_speed, "below": last.below, "above": last.above,
                          "band": list(last.band)}
        return values

    def load_state_dict(self, plain: dict) -> None:
        w = self.worlds
        w.reorders = int(plain.get("reorders", w.reorders))
        w.list_builds = int(plain.get("list_builds", w.list_builds))
        for key, array in (("threshold", w.threshold), ("_list_threshold", w._list_threshold),
                           ("_list_skin", w._list_skin), ("_drift", w._drift)):
            if key in plain:
                array[0] = float(plain[key])
        if "_list_valid" in plain:
            w._list_valid[0] = bool(plain["_list_valid"])
        if "_speeds" in plain:
            a, b = (float(x) for x in plain["_speeds"])
            w._speeds = (np.array([a]), np.array([b]))
        if isinstance(plain.get("last"), dict):
            d = plain["last"]
            self.last = IterationStats(int(d["springs"]), int(d["min_valence"]), int(d["max_valence"]),
                                       float(d["max_speed"]), int(d.get("below", 0)), int(d.get("above", 0)),
                                       tuple(d.get("band", self.valence_band)))
