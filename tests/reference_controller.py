"""The controller's rules in plain Python, one world at a time: the reference the device controller
(``kernels/control.py`` through :class:`~warp_lattice.engine.control.DeviceControl`) is held to, decision for
decision (rules, phases, events, counters, draws and kicks, bit for bit).

The rules are those of :mod:`warp_lattice.engine.controller`'s docstring (thesis Appendix I.6-I.7 and our rules
where the literal ones fail).
"""

from __future__ import annotations

import math

from warp_lattice.engine import draws
from warp_lattice.engine.controller import Controller, Decision, Phase
from warp_lattice.engine.iteration import IterationStats
from warp_lattice.scene.params import ControllerParams


def stats(min_valence: int, max_valence: int, max_speed: float, below: int | None = None, above: int | None = None,
          band: tuple[int, int] = (3, 12), moving: int = 0) -> IterationStats:
    """An iteration's statistics for the band ``band``; a count not given is one node at each extreme valence outside
    the band (0 where the extreme is inside)."""
    if below is None:
        below = int(min_valence < band[0])
    if above is None:
        above = int(max_valence > band[1])
    return IterationStats(0, min_valence, max_valence, max_speed, below, above, band, moving)


class ReferenceController(Controller):
    """A :class:`Controller` that advances itself: :meth:`update` once per iteration."""

    def update(self, s: IterationStats) -> Decision:
        """Apply the rules to the statistics of the iteration just done."""
        if self.done:
            return Decision(self.l0, self.pad, "done")
        p, step = self.params, self.scale.l0_step
        self.iteration += 1
        events: list[str] = []
        travelling = self.phase if self.phase in (Phase.PAD_DOWN, Phase.PAD_UP) else None

        low, high = self.out_of_band(s)
        self._window_above = max(self._window_above, self._above_allowed(s))
        self._window_below = max(self._window_below, self._below_allowed(s))
        if self.phase is Phase.RELAX and not self.refill_settled:
            self.refill_above = max(self.refill_above, self._above_allowed(s))
        ceiling = self._relax_ceiling()
        if low and high:
            rule = "breaker"
            u, sign = draws.uniform(self.key, self.draws), draws.uniform(self.key, self.draws + 1)
            self.draws += 2
            size = (p.breaker_min_steps + (p.breaker_max_steps - p.breaker_min_steps) * u) * step
            if sign >= 0.5:
                self.l0 -= size
            elif ceiling is not None and self.l0 + size > ceiling:  # failure mode 11: held
                self.counters.relax_held += 1
            else:
                self.l0 += size
            self.counters.breaker += 1
            self._window_breakers += 1
        elif high:
            rule = "lower"
            above = self._above_allowed(s)
            judged = p.lower_follow_ratio > 0
            height = self._pressed_height()
            if judged and (self.lower_from < 0 or above < self.lower_from_above):
                self.lower_from, self.lower_from_above = self.l0 / height, above
            elif judged:  # judged from the highest l0 of the run (the refill may have raised it since)
                self.lower_from = max(self.lower_from, self.l0 / height)
            self.l0 -= step
            self.lowered = True
            self.counters.lower += 1
            self._window_lowers += 1
            if judged and self.l0 / height * p.lower_follow_ratio < self.lower_from:
                # lower_from stays: a node that passes 12 later, while l0 is still below the bound, is let be at once
                self.let_be, self.lowered = above, False  # nor does a futile lowering lock expansion
                self.counters.lower_futile += 1

        elif low and ceiling is not None and self.l0 + step > ceiling:
            rule = "wait"  # failure mode 11: held; a still lattice's nodes below the band are let be
            self.counters.relax_held += 1
            self.counters.wait += 1
            if not self._moving(s):
                self.let_be_below = self._below_allowed(s)
        elif low:
            rule = "raise"
            self.l0 += step
            self.counters.raise_ += 1
            self._window_raises += 1
        elif self._refilling():
            rule = "refill"
            self.l0 = min(self.l0 + step, self.refill_target)
            self.counters.refill += 1
            self._window_raises += 1
        elif self._moving(s):
            rule = self._expand_or_wait()
        else:
            rule = "equilibrium"
            self.counters.equilibrium += 1
            self._on_equilibrium(events)
        self.l0 = max(self.l0, 0.0)
        refilling = self.phase is Phase.RELAX or (self.phase is Phase.GROW and self.grow_refill_from > 0)
        if refilling and not self.refill_settled:
            self._track_refill()
        if travelling is not None:  # the pad moves after the rules judged the iteration it was used in
            self._move_pad(events)

        sigma, seed = self._jam_check()
        if sigma > 0:
            events.append("jam_kick")
        return Decision(self.l0, self.pad, rule, sigma, seed, tuple(events))

    def _moving(self, s: IterationStats) -> bool:
        """Whether the lattice still moves: the largest move at v_eps or more, or, with a still allowance (this
        phase's), more nodes than it moving that fast."""
        between = self.phase is Phase.PAD_HOLD or (
            self.phase is Phase.RELAX and self.compressions < self.compression.count)
        allow = self.still_allowance_between if between else self.still_allowance
        return s.moving > allow if allow >= 0 else s.max_speed >= self.scale.v_eps

    def out_of_band(self, s: IterationStats) -> tuple[bool, bool]:
        """(too many nodes below the band, too many above it)."""
        return self._below_allowed(s) > self.let_be_below, self._above_allowed(s) > self.let_be

    def _pressed_height(self) -> float:
        """The envelope's height under the pad over its full height, as a lattice pressed into it shrinks: 1 - depth
        times the pad's travel so far while it moves down (1 outside the compression, 1 - depth after)."""
        if self.phase is Phase.PAD_DOWN:
            span = self.pad_top - self.pad_bottom
            if span > 0:
                return 1.0 - self.compression.depth * ((self.pad_top - self.pad) / span)
            return 1.0
        if self.phase in (Phase.PAD_HOLD, Phase.PAD_UP):
            return 1.0 - self.compression.depth
        return 1.0

    def _below_allowed(self, s: IterationStats) -> int:
        """Nodes below the band beyond the outlier allowance."""
        assert s.band == (self.params.valence_min, self.params.valence_max), "counts of another band"
        return s.below - self.outlier_allowance

    def _above_allowed(self, s: IterationStats) -> int:
        """Nodes above the band beyond the outlier allowance."""
        return s.above - self.outlier_allowance

    def _move_pad(self, events: list[str]) -> None:
        if self.phase is Phase.PAD_DOWN:
            self.pad = max(self.pad - self.scale.pad_step, self.pad_bottom)
            if self.pad <= self.pad_bottom:
                self._enter(Phase.PAD_HOLD)
        elif self.phase is Phase.PAD_UP:
            self.pad = min(self.pad + self.scale.pad_step, self.pad_top)
            if self.pad >= self.pad_top:
                self.compressions += 1
                events.append("compression_done")
                self._enter(Phase.RELAX)

    def _refilling(self) -> bool:
        """Whether l0 grows back to the before-compression l0 (``refill``: the pad is back, l0 is below it), or to the
        growth's refill target (failure mode 8; 0 until the growth's still lattice did not fill)."""
        return (self.phase in (Phase.RELAX, Phase.GROW) and self.params.refill
                and self.l0 < self.refill_target)

    def _relax_ceiling(self) -> float | None:
        """Failure mode 11: the l0 no rule rises past in a relax ((1 + relax_l0_over) times the refill's target);
        None outside a relax or with the margin off."""
        if self.phase is Phase.RELAX and self.params.relax_l0_over > 0:
            return self.refill_target * (1.0 + self.params.relax_l0_over)
        return None

    def _expand_or_wait(self) -> str:
        if not self.expansion_allowed():
            self.counters.wait += 1
            return "wait"
        step = self.scale.l0_step
        if self.phase is Phase.RELAX and self.params.relax_l0_cap > 0:
            cap = self.params.relax_l0_cap * self.l0_before
            if self.l0 + step > cap:
                self.counters.expand_capped += 1
                return "wait"
        ceiling = self._relax_ceiling()
        if ceiling is not None and self.l0 + step > ceiling:
            self.counters.expand_capped += 1
            return "wait"
        self.l0 += step
        self.counters.expand += 1
        return "expand"

    def _on_equilibrium(self, events: list[str]) -> None:
        if self.phase is Phase.GROW:
            if self._grow_more():
                return
            self.l0_before = self.l0
            events.append("before_compression")
            if self.compression.count == 0:
                events.append("after_compression")
                self._enter(Phase.DONE)
            else:
                self._enter(Phase.PAD_DOWN)
        elif self.phase is Phase.PAD_HOLD:
            self._enter(Phase.PAD_UP)
        elif self.phase is Phase.RELAX:
            if self._refill_more():
                return
            if self.compressions >= self.compression.count:
                events.append("after_compression")
                self._enter(Phase.DONE)
            else:
                self._enter(Phase.PAD_DOWN)

    def _track_refill(self) -> None:
        """The refill's progress: a new highest l0, or, after ``refill_stall_windows`` jam windows without one while
        l0 is below its target, the refill stops at this l0 (``refill_settled``)."""
        if self.l0 > self.relax_peak:
            self.relax_peak, self.relax_peak_iteration = self.l0, self.iteration
        elif self.l0 < self.refill_target and self.iteration - self.relax_peak_iteration >= (
                self.params.refill_stall_windows * self.params.jam_window):
            self.refill_settled = True
            self.refill_target = self.l0

    def _refill_more(self) -> bool:
        """At the end of ``relax``: whether the still lattice misses the envelope (``fill_probe``) and l0 may grow
        further; then the refill target rises by ``refill_growth`` (at most to the relax cap) and ``relax`` goes on."""
        p = self.params
        if not p.refill or self.fill_probe is None:
            return False
        cap = p.relax_l0_cap * self.l0_before if p.relax_l0_cap > 0 else math.inf
        if self.refill_settled:
            return self._past_band(cap)
        if self.refill_target >= cap or self.fill_probe():
            return False
        self.refill_target = min(self.refill_target * (1.0 + p.refill_growth), cap)
        self.counters.fill_checks += 1
        return True

    def _past_band(self, cap: float) -> bool:
        """A settled refill at its still lattice (failure mode 9): where it does not fill and the band pushed the refill
        back, the refill's most nodes above the band are let be and it aims at l0_before again (or refill_growth past
        this l0, at most the cap)."""
        p = self.params
        band = p.refill_past_band and self.refill_above > self.let_be
        settled_check = p.relax_l0_over > 0 or (p.refill_settled_check and (  # (rules 11 and 12: any settled refill)
            not p.refill_settled_check_last or self.compressions >= self.compression.count))
        if not (band or settled_check) or self.l0 >= cap or self.fill_probe():
            return False
        self.let_be, self.refill_settled = max(self.let_be, self.refill_above), False
        self.relax_peak, self.relax_peak_iteration = self.l0, self.iteration
        self.refill_target = min(max(self.l0_before, self.l0 * (1.0 + p.refill_growth)), cap)
        self.counters.refill_past_band += 1
        return True

    def _grow_more(self) -> bool:
        """At the growth's equilibrium: whether the still lattice misses the envelope (``fill_probe``) and l0 may grow
        further (failure mode 8); then the refill target rises by ``refill_growth`` (from this l0 the first time, at
        most to ``grow_refill_cap`` times that l0) and the growth goes on."""
        p = self.params
        if not p.refill or self.fill_probe is None or self.refill_settled or p.grow_refill_cap <= 0:
            return False
        if self.grow_refill_from > 0 and self.refill_target >= p.grow_refill_cap * self.grow_refill_from:
            return False
        if self.fill_probe():
            return False
        base = self.refill_target
        if self.grow_refill_from <= 0:
            base = self.grow_refill_from = self.l0
            self.relax_peak, self.relax_peak_iteration = self.l0, self.iteration
        self.refill_target = min(base * (1.0 + p.refill_growth), p.grow_refill_cap * self.grow_refill_from)
        self.counters.grow_fill_checks += 1
        return True

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.lowered = False
        self.lower_from, self.let_be, self.let_be_below = -1.0, 0, 0
        if phase is Phase.RELAX:
            self.refill_target = self.l0_before
            self.relax_peak, self.relax_peak_iteration, self.refill_settled = self.l0, self.iteration, False
            self.refill_above = 0

    def _jam_check(self) -> tuple[float, int]:
        p = self.params
        if self.iteration % p.jam_window:
            return 0.0, 0
        net = abs(self.l0 - self._window_l0)
        if self.phase in (Phase.PAD_DOWN, Phase.PAD_UP) and not self.params.jam_during_pad_travel:
            # the pad drives the lattice: flips while it travels are its doing, and end when it stops
            self._window_raises = self._window_lowers = self._window_breakers = 0
            self._window_above = self._window_below = 0
            self._window_l0 = self.l0
            return 0.0, 0
        alternating = (
            self._window_raises >= p.jam_min_flips
            and self._window_lowers >= p.jam_min_flips
            and net <= p.jam_max_net_steps * self.scale.l0_step
        )
        # the breaker fires only while a node is below the band and another above it: firing that
        # often in one window is a jam its random l0 steps are not freeing (their walk is no progress)
        jammed = alternating or self._window_breakers >= p.jam_min_flips
        above, below = self._window_above, self._window_below
        self._window_raises = self._window_lowers = self._window_breakers = 0
        self._window_above = self._window_below = 0
        self._window_l0 = self.l0
        if not jammed:
            self._kick_level = max(self._kick_level - 1, 0)
            return 0.0, 0
        if 0 < p.jam_let_be_level <= self._kick_level:  # failure mode 7: the kicks did not free it
            self.let_be = max(self.let_be, above)
            self.let_be_below = max(self.let_be_below, below)
            self.counters.jam_let_be += 1
            if p.let_be_holds_l0 and self.phase in (Phase.RELAX, Phase.GROW):  # the phase's refill ends here
                self.refill_target = min(self.refill_target, self.l0)
                self.refill_settled = True
            return 0.0, 0
        fraction = kick_fraction(p, self._kick_level)
        self._kick_level += 1
        self.counters.jam_kicks += 1
        u = draws.uniform(self.key, self.draws)
        self.draws += 1
        return fraction * self.l0, draws.kick_seed(u)


def kick_fraction(p: ControllerParams, level: int) -> float:
    """The jam kick's size over l0 at kick level ``level``: kick_fraction times kick_growth ``level`` times (one
    product at a time, as the device computes it), at most kick_max_fraction."""
    fraction = p.kick_fraction
    for _ in range(level):
        if fraction >= p.kick_max_fraction:
            break
        fraction *= p.kick_growth
    return min(fraction, p.kick_max_fraction)
