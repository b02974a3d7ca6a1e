"""B scalar :class:`~warp_lattice.controller.Controller` s advanced together, over arrays of length B.

:meth:`BatchController.update` takes the reduced statistics of B independent lattices ("worlds") and
gives each world exactly the decision its own Controller would give: the same float64 operations in
the same order (bit-identical l0, pad and kick sigma), the same rules, phases, events, counters and jam
kicks, and the same draws from that world's own Generator. Only the worlds whose scalar update would
draw (breaker, jam kick) are visited in a Python loop; everything else is vectorised.

Cost: about 25-30 us per update for B=410 on a 2-core CPU when no world draws, plus about 2 us per drawing world.

Each world's rule is a function of eight booleans per world (below the band, above it, moving, lowered
with the lock on, over the relax cap; the phase's pad lock, relax cap and done): they are packed into a
byte and looked up in a 256-entry table built from the scalar rule order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .controller import Controller, Decision, Phase

PHASES = (Phase.GROW, Phase.PAD_DOWN, Phase.PAD_HOLD, Phase.PAD_UP, Phase.RELAX, Phase.DONE)
"""Phase code -> :class:`~warp_lattice.controller.Phase`."""
PHASE_CODES = {phase: code for code, phase in enumerate(PHASES)}
"""Phase -> phase code."""
GROW, PAD_DOWN, PAD_HOLD, PAD_UP, RELAX, DONE = range(6)

RULES = ("breaker", "lower", "raise", "expand", "wait", "equilibrium", "done", "refill")
"""Rule code -> the scalar rule name."""
_BREAKER, _LOWER, _RAISE, _EXPAND, _WAIT, _EQUILIBRIUM, _DONE, _CAPPED, _REFILL = range(9)
"""Internal rule codes: RULES, 7 for a wait at the relax cap (counted as ``expand_capped``), 8 for a refill step
(not in the table: it replaces the motion rules where the world refills)."""
_CODES = 9
_COUNTERS = ("breaker", "lower", "raise_", "expand", "wait", "equilibrium", None, "expand_capped", "refill")
"""ControllerCounters field of each internal rule code."""
_PUBLIC_REFILL = 7
"""The RULES code of a refill step."""

_LOW, _HIGH, _MOVING, _LOCKED, _OVER_CAP, _PAD_LOCK, _RELAX_CAP, _INACTIVE = range(8)
"""Bit (column) of each boolean the rule depends on."""


def _rule_of(bits: int) -> int:
    """The internal rule code for one combination of the eight booleans: the scalar update's order."""
    on = [bool(bits >> k & 1) for k in range(8)]
    if on[_INACTIVE]:
        return _DONE
    if on[_LOW] and on[_HIGH]:
        return _BREAKER
    if on[_HIGH]:
        return _LOWER
    if on[_LOW]:
        return _RAISE
    if not on[_MOVING]:
        return _EQUILIBRIUM
    if on[_PAD_LOCK] or on[_LOCKED]:
        return _WAIT
    if on[_RELAX_CAP] and on[_OVER_CAP]:
        return _CAPPED
    return _EXPAND


_TABLE = np.array([_rule_of(b) for b in range(256)], dtype=np.int8)
"""Packed booleans -> internal rule code."""
_PUBLIC = np.array([0, 1, 2, 3, 4, 5, 6, _WAIT], dtype=np.int8)[_TABLE]
"""Packed booleans -> RULES code."""
_GATHER = np.uint64(0x0102040810204080)
"""Times eight 0/1 bytes (little-endian uint64), bits 56-63 hold byte k at bit 56 + k."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass
class BatchDecision:
    """What each world's next iteration uses, and what happened; arrays of length B (read-only)."""

    l0: np.ndarray
    """float64[B], scene units."""
    pad_height: np.ndarray
    """float64[B], scene units."""
    rule: np.ndarray
    """int8[B], codes into :data:`RULES`."""
    kick_sigma: np.ndarray
    """float64[B], velocity kick std per axis (0: none)."""
    kick_seed: np.ndarray
    """int64[B] (0 where no jam was kicked)."""
    events: list[tuple[int, str]] = field(default_factory=list)
    """(world, event) pairs, in world order; per world the order of the scalar ``Decision.events``."""

    def decision(self, w: int) -> Decision:
        """World w's scalar :class:`~warp_lattice.controller.Decision`."""
        return Decision(float(self.l0[w]), float(self.pad_height[w]), RULES[self.rule[w]],
                        float(self.kick_sigma[w]), int(self.kick_seed[w]),
                        tuple(name for i, name in self.events if i == w))


class BatchController:
    """B controllers advanced together; each world's decisions equal its scalar Controller's.

    The state is copied from the Controllers at construction (any state: fresh, part-way, restored
    from a checkpoint, done) and lives in arrays; :meth:`sync_to` writes it back. Each Controller needs
    its own Generator: the draws of a world continue its stream. Parameters, scales and pad limits are
    read once, at construction; changes made to the Controllers later (updates after :meth:`sync_to`
    included) are not seen: build a new BatchController to go on from them.
    """

    def __init__(self, controllers: Sequence[Controller]):
        ctrls = tuple(controllers)
        if not ctrls:
            raise ValueError("BatchController needs at least one Controller")
        if len({id(c) for c in ctrls}) != len(ctrls):
            raise ValueError("the same Controller appears more than once")
        if len({id(c.rng) for c in ctrls}) != len(ctrls):
            raise ValueError("each Controller needs its own Generator (the draws of a world are its own stream)")
        self.controllers = ctrls
        n = len(ctrls)
        params = [c.params for c in ctrls]
        self._params = params
        self._rngs = [c.rng for c in ctrls]
        self._steps = [c.scale.l0_step for c in ctrls]

        def f64(values) -> np.ndarray:
            return np.array(list(values), dtype=np.float64)

        def i64(values) -> np.ndarray:
            return np.array(list(values), dtype=np.int64)

        def flag(values) -> np.ndarray:
            return np.array([bool(v) for v in values], dtype=bool)

        # per-world constants
        self._step = f64(self._steps)
        self._v_eps = f64(c.scale.v_eps for c in ctrls)
        self._pad_step = f64(c.scale.pad_step for c in ctrls)
        self._pad_top = f64(c.pad_top for c in ctrls)
        self._pad_bottom = f64(c.pad_bottom for c in ctrls)
        self._allow = i64(c.outlier_allowance for c in ctrls)
        self._vmin = i64(p.valence_min for p in params)
        self._vmax = i64(p.valence_max for p in params)
        self._count = i64(c.compression.count for c in ctrls)
        self._no_pad_expand = ~flag(p.expand_during_pad for p in params)
        self._lock = flag(p.lock_expansion_after_lowering for p in params)
        self._relax_cap = f64(p.relax_l0_cap for p in params)
        self._cap_on = self._relax_cap > 0
        self._window = i64(p.jam_window for p in params)
        self._min_flips = i64(p.jam_min_flips for p in params)
        self._net_limit = f64(p.jam_max_net_steps * c.scale.l0_step for p, c in zip(params, ctrls, strict=True))
        self._jam_travel = flag(p.jam_during_pad_travel for p in params)
        self._refill_on = flag(p.refill for p in params)
        self._refill_growth = f64(p.refill_growth for p in params)
        self._base = np.arange(n, dtype=np.int64) * _CODES
        dl0 = np.full((n, _CODES), -0.0)  # l0 + (-0.0) is l0, bit for bit
        dl0[:, _LOWER] = -self._step
        dl0[:, _RAISE] = self._step
        dl0[:, _EXPAND] = self._step
        dl0[:, _REFILL] = self._step
        self._dl0 = dl0.reshape(-1)
        self.fill_probe: Callable[[int], bool] | None = None
        """Called with a world still after its refill: whether it fills its envelope (None: all taken as filled)."""

        # state
        self._phase = np.array([PHASE_CODES[Phase(c.phase)] for c in ctrls], dtype=np.int8)
        self._l0 = _readonly(f64(c.l0 for c in ctrls))
        self._pad = _readonly(f64(c.pad for c in ctrls))
        self._compressions = i64(c.compressions for c in ctrls)
        self._lowered = flag(c.lowered for c in ctrls)
        self._l0_before = f64(c.l0_before for c in ctrls)
        self._refill_target = f64(c.refill_target for c in ctrls)
        self._relax_peak = f64(c.relax_peak for c in ctrls)
        self._relax_peak_it = i64(c.relax_peak_iteration for c in ctrls)
        self._refill_settled = flag(c.refill_settled for c in ctrls)
        self._stall = i64(p.refill_stall_windows * p.jam_window for p in params)
        self._fill_checks = i64(c.counters.fill_checks for c in ctrls)
        self._cap_l0 = self._relax_cap * self._l0_before
        self._iteration = i64(c.iteration for c in ctrls)
        self._next_jam = (self._iteration // self._window + 1) * self._window
        hist = np.zeros((n, _CODES), dtype=np.int64)
        for code, name in enumerate(_COUNTERS):
            if name is not None:
                hist[:, code] = [getattr(c.counters, name) for c in ctrls]
        self._hist = hist
        self._hist_flat = hist.reshape(-1)
        # rule counts at the start of the jam window (breaker, lower, raise + refill)
        self._window_start = self._window_counts(np.arange(n)) - np.array(
            [[c._window_breakers, c._window_lowers, c._window_raises] for c in ctrls], dtype=np.int64)
        self._window_l0 = f64(c._window_l0 for c in ctrls)
        self._kick_level = i64(c._kick_level for c in ctrls)
        self._jam_kicks = i64(c.counters.jam_kicks for c in ctrls)
        self._bits = np.zeros((n, 8), dtype=bool)
        self._packed = self._bits.view("<u8")[:, 0]
        self._zero_sigma = _readonly(np.zeros(n))
        self._zero_seed = _readonly(np.zeros(n, dtype=np.int64))
        self._derive()

    def __len__(self) -> int:
        return len(self.controllers)

    def _window_counts(self, idx: np.ndarray) -> np.ndarray:
        """(len(idx), 3) the rule counts the jam window compares: breaker, lower, raise (refill steps included)."""
        h = self._hist[idx]
        return np.column_stack([h[:, _BREAKER], h[:, _LOWER], h[:, _RAISE] + h[:, _REFILL]])

    def _derive(self) -> None:
        """The masks that follow from the phases (after any phase change)."""
        ph = self._phase
        self._active = ph != DONE
        down, up = ph == PAD_DOWN, ph == PAD_UP
        travel = down | up
        self._any_travel = bool(travel.any())
        self._waits = self._active & ~travel  # phases that an equilibrium ends
        self._bits[:, _PAD_LOCK] = (travel | (ph == PAD_HOLD)) & self._no_pad_expand
        self._bits[:, _RELAX_CAP] = (ph == RELAX) & self._cap_on
        self._bits[:, _INACTIVE] = ~self._active
        self._pad_delta = np.where(down, -self._pad_step, np.where(up, self._pad_step, -0.0))
        self._pad_lo = np.where(down, self._pad_bottom, -np.inf)
        self._pad_hi = np.where(up, self._pad_top, np.inf)

    def update(self, min_valence, max_valence, max_speed, below=None, above=None) -> BatchDecision:
        """Apply the rules to the statistics of the iteration just done, every argument of length B.

        ``below`` / ``above``: nodes outside each world's own band (valence_min, valence_max); None
        (either): not counted, the rules use ``min_valence`` / ``max_valence``, as the scalar Stats.
        ``max_speed``: largest |v|, scene units per iteration.
        """
        bits, active = self._bits, self._active
        if below is None or above is None:
            np.less(min_valence, self._vmin, out=bits[:, _LOW])
            np.greater(max_valence, self._vmax, out=bits[:, _HIGH])
        else:
            np.greater(below, self._allow, out=bits[:, _LOW])
            np.greater(above, self._allow, out=bits[:, _HIGH])
        np.greater_equal(max_speed, self._v_eps, out=bits[:, _MOVING])
        np.logical_and(self._lock, self._lowered, out=bits[:, _LOCKED])
        l0 = self._l0
        np.greater(l0 + self._step, self._cap_l0, out=bits[:, _OVER_CAP])
        packed = (self._packed * _GATHER) >> np.uint64(56)
        code = _TABLE[packed]
        public = _PUBLIC[packed]
        refill = (self._phase == RELAX) & self._refill_on & (l0 < self._refill_target) & (code >= _EXPAND) & \
            (code != _DONE)  # the refill step comes before the motion rules
        any_refill = bool(np.count_nonzero(refill))
        if any_refill:
            code = np.where(refill, _REFILL, code)
            public = np.where(refill, _PUBLIC_REFILL, public)
        at = self._base + code
        l0 = l0 + self._dl0[at]  # raise, expand, refill: += l0_step; lower: -= l0_step
        if any_refill:
            l0 = np.where(refill, np.minimum(l0, self._refill_target), l0)
        np.add.at(self._hist_flat, at, 1)
        np.logical_or(self._lowered, code == _LOWER, out=self._lowered)
        self._iteration += active
        events: list[tuple[int, int, str]] = []  # (world, rank, name); by rank: the order of one scalar update
        changed = False

        breakers = code == _BREAKER
        if np.count_nonzero(breakers):
            for w in np.flatnonzero(breakers).tolist():
                p, rng = self._params[w], self._rngs[w]
                size = rng.uniform(p.breaker_min_steps, p.breaker_max_steps) * self._steps[w]
                l0[w] = float(l0[w]) + (size if rng.random() < 0.5 else -size)
        settled = (code == _EQUILIBRIUM) & self._waits
        if np.count_nonzero(settled):
            self._on_equilibrium(np.flatnonzero(settled), l0, events)
            changed = True
        negative = l0 < 0.0
        if np.count_nonzero(negative):
            l0[negative & active] = 0.0
        self._l0 = _readonly(l0)
        self._track_refill(l0)

        if self._any_travel:  # the masks of the phases at the start of the update
            x = self._pad + self._pad_delta
            x = np.where(self._pad_lo > x, self._pad_lo, x)  # max(pad - pad_step, pad_bottom)
            x = np.where(self._pad_hi < x, self._pad_hi, x)  # min(pad + pad_step, pad_top)
            arrived = (x <= self._pad_lo) | (x >= self._pad_hi)
            self._pad = _readonly(x)
            if np.count_nonzero(arrived):
                self._on_arrival(np.flatnonzero(arrived), events)
                changed = True
        if changed:
            self._derive()

        sigma, seed = self._zero_sigma, self._zero_seed
        due = self._iteration == self._next_jam
        if np.count_nonzero(due):
            sigma, seed = self._jam_check(np.flatnonzero(due), events)
        if events:
            events.sort()
        return BatchDecision(self._l0, self._pad, _readonly(public), sigma, seed,
                             [(w, name) for w, _, name in events])

    def _track_refill(self, l0: np.ndarray) -> None:
        """The scalar ``_track_refill`` of the worlds in relax after this update's equilibria (before the pad's)."""
        watch = (self._phase == RELAX) & ~self._refill_settled
        if not np.count_nonzero(watch):
            return
        it = self._iteration
        rise = watch & (l0 > self._relax_peak)
        self._relax_peak = np.where(rise, l0, self._relax_peak)
        self._relax_peak_it = np.where(rise, it, self._relax_peak_it)
        stall = watch & ~rise & (l0 < self._refill_target) & (it - self._relax_peak_it >= self._stall)
        if np.count_nonzero(stall):
            self._refill_settled |= stall
            self._refill_target = np.where(stall, l0, self._refill_target)

    def _on_equilibrium(self, idx: np.ndarray, l0: np.ndarray, events: list) -> None:
        """Equilibrium in grow, pad_hold or relax (worlds idx): the next phase; a world in relax that does not fill
        its envelope (``fill_probe``) refills further instead (the scalar ``Controller._refill_more``)."""
        ph = self._phase[idx]
        if self.fill_probe is not None:
            more = np.zeros(len(idx), dtype=bool)
            cap = np.where(self._cap_on, self._cap_l0, np.inf)
            for k in np.flatnonzero((ph == RELAX) & self._refill_on[idx] & ~self._refill_settled[idx]).tolist():
                w = int(idx[k])
                if self._refill_target[w] >= cap[w] or self.fill_probe(w):
                    continue
                self._refill_target[w] = min(float(self._refill_target[w]) * (1.0 + float(self._refill_growth[w])),
                                             float(cap[w]))
                self._fill_checks[w] += 1
                more[k] = True
            if more.any():
                idx, ph = idx[~more], ph[~more]
        grow = ph == GROW
        g = idx[grow]
        self._l0_before[g] = l0[g]
        self._cap_l0[g] = self._relax_cap[g] * l0[g]
        count = self._count[idx]
        finish = (grow & (count == 0)) | ((ph == RELAX) & (self._compressions[idx] >= count))
        self._phase[idx] = np.where(ph == PAD_HOLD, PAD_UP, np.where(finish, DONE, PAD_DOWN))
        self._lowered[idx] = False
        events.extend((w, 0, "before_compression") for w in g.tolist())
        events.extend((w, 1, "after_compression") for w in idx[finish].tolist())

    def _on_arrival(self, idx: np.ndarray, events: list) -> None:
        """The pad reached the bottom (-> pad_hold) or the top (one compression done, -> relax)."""
        top = self._phase[idx] == PAD_UP
        u = idx[top]
        self._compressions[u] += 1
        self._refill_target[u] = self._l0_before[u]
        self._relax_peak[u] = self._l0[u]
        self._relax_peak_it[u] = self._iteration[u]
        self._refill_settled[u] = False
        self._phase[idx] = np.where(top, RELAX, PAD_HOLD)
        self._lowered[idx] = False
        events.extend((w, 2, "compression_done") for w in u.tolist())

    def _jam_check(self, idx: np.ndarray, events: list) -> tuple[np.ndarray, np.ndarray]:
        """The jam detector at the end of a window (worlds idx); the kicks' sigma and seed, length B."""
        self._next_jam[idx] += self._window[idx]
        ph = self._phase[idx]
        skip = ((ph == PAD_DOWN) | (ph == PAD_UP)) & ~self._jam_travel[idx]
        counts = self._window_counts(idx)
        breakers, lowers, raises = (counts - self._window_start[idx]).T
        l0 = self._l0[idx]
        net = np.abs(l0 - self._window_l0[idx])
        flips = self._min_flips[idx]
        alternating = (raises >= flips) & (lowers >= flips) & (net <= self._net_limit[idx])
        jammed = (alternating | (breakers >= flips)) & ~skip
        self._window_start[idx] = counts
        self._window_l0[idx] = l0
        calm = idx[~(jammed | skip)]
        self._kick_level[calm] = np.maximum(self._kick_level[calm] - 1, 0)
        if not jammed.any():
            return self._zero_sigma, self._zero_seed
        sigma, seed = np.zeros(len(self.controllers)), np.zeros(len(self.controllers), dtype=np.int64)
        for w in idx[jammed].tolist():
            p, level = self._params[w], int(self._kick_level[w])
            fraction = min(p.kick_fraction * p.kick_growth**level, p.kick_max_fraction)
            self._kick_level[w] = level + 1
            self._jam_kicks[w] += 1
            sigma[w] = fraction * float(self._l0[w])
            seed[w] = int(self._rngs[w].integers(1, 2**31 - 1))
            if sigma[w] > 0:
                events.append((w, 3, "jam_kick"))
        return _readonly(sigma), _readonly(seed)

    def sync_to(self) -> None:
        """Write each world's state into its Controller (Python numbers), so it reads, saves and updates on."""
        phase, l0, pad = self._phase.tolist(), self._l0.tolist(), self._pad.tolist()
        compressions, lowered = self._compressions.tolist(), self._lowered.tolist()
        l0_before, iteration = self._l0_before.tolist(), self._iteration.tolist()
        hist, jam_kicks = self._hist.tolist(), self._jam_kicks.tolist()
        window = (self._window_counts(np.arange(len(self.controllers))) - self._window_start).tolist()
        targets, fill_checks = self._refill_target.tolist(), self._fill_checks.tolist()
        peaks, peak_its = self._relax_peak.tolist(), self._relax_peak_it.tolist()
        settled = self._refill_settled.tolist()
        window_l0, kick_level = self._window_l0.tolist(), self._kick_level.tolist()
        for w, c in enumerate(self.controllers):
            c.phase = PHASES[phase[w]]
            c.l0, c.pad, c.compressions, c.lowered = l0[w], pad[w], compressions[w], lowered[w]
            c.l0_before, c.iteration = l0_before[w], iteration[w]
            for code, name in enumerate(_COUNTERS):
                if name is not None:
                    setattr(c.counters, name, hist[w][code])
            c.counters.jam_kicks = jam_kicks[w]
            c.refill_target, c.counters.fill_checks = targets[w], fill_checks[w]
            c.relax_peak, c.relax_peak_iteration, c.refill_settled = peaks[w], peak_its[w], settled[w]
            c._window_breakers, c._window_lowers, c._window_raises = window[w]
            c._window_l0, c._kick_level = window_l0[w], kick_level[w]

    @property
    def done(self) -> np.ndarray:
        """bool[B]: the world has finished (phase done)."""
        return self._phase == DONE

    @property
    def l0(self) -> np.ndarray:
        """float64[B] (read-only), scene units."""
        return self._l0

    @property
    def pad(self) -> np.ndarray:
        """float64[B] (read-only), pad heights, scene units."""
        return self._pad

    @property
    def phase(self) -> np.ndarray:
        """int8[B], codes into :data:`PHASES` (a copy)."""
        return self._phase.copy()

    @property
    def compressions(self) -> np.ndarray:
        """int64[B], compressions done (a copy)."""
        return self._compressions.copy()

    @property
    def iteration(self) -> np.ndarray:
        """int64[B], updates applied to each world (a copy)."""
        return self._iteration.copy()
