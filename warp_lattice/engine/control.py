"""The controller of B worlds on the device (``kernels/control.py``): one update is two launches, issued inside the
iteration's graph (:meth:`DeviceControl.launch`) and read after it (:meth:`DeviceControl.decide`, which asks the fill
probe and updates again the worlds whose lattice does not fill).

:class:`DeviceControl` holds the rows of every world (constants and state, laid out in the kernels' module
docstring), starts from the state of each world's :class:`~warp_lattice.engine.controller.Controller` and writes it
back (``sync_to``); its decisions are those of the plain rules of ``tests/reference_controller.py``: the same float64
operations, rules, phases, events, counters, draws and kicks, bit for bit. Its statistics are the stepper's device
array (int32 (B, WS): valence counts and the largest speed's float32 bits), read where it is; the host reads back the
rows a loop needs (rules, events, the probe's request, l0 and pad).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from warp_lattice.engine.controller import Controller, ControllerCounters, Decision, Phase
from warp_lattice.kernels import control as kc

PHASES = (Phase.GROW, Phase.PAD_DOWN, Phase.PAD_HOLD, Phase.PAD_UP, Phase.RELAX, Phase.DONE)
"""Phase code (kernels/control.py's GROW ... DONE) -> :class:`~warp_lattice.engine.controller.Phase`."""
PHASE_CODES = {phase: code for code, phase in enumerate(PHASES)}
"""Phase -> phase code."""
_DONE = PHASE_CODES[Phase.DONE]
RULES = ("breaker", "lower", "raise", "expand", "wait", "equilibrium", "done", "refill")
"""Rule code (kernels/control.py's R_*) -> the scalar rule name."""

EVENTS = tuple((int(bit.value), name) for bit, name in zip(
    (kc.E_BEFORE, kc.E_AFTER, kc.E_COMPRESSION, kc.E_KICK),
    ("before_compression", "after_compression", "compression_done", "jam_kick"), strict=True))
"""Event bit (kernels/control.py's E_*) -> name, in the order of a scalar Decision's events."""
_COUNTER_COLUMNS = (("breaker", kc.SI_C_BREAKER), ("lower", kc.SI_C_LOWER), ("raise_", kc.SI_C_RAISE),
                    ("expand", kc.SI_C_EXPAND), ("expand_capped", kc.SI_C_CAPPED), ("refill", kc.SI_C_REFILL),
                    ("fill_checks", kc.SI_C_FILL_CHECKS), ("wait", kc.SI_C_WAIT),
                    ("equilibrium", kc.SI_C_EQUILIBRIUM), ("jam_kicks", kc.SI_C_JAM_KICKS),
                    ("lower_futile", kc.SI_C_FUTILE), ("jam_let_be", kc.SI_C_LET_BE),
                    ("grow_fill_checks", kc.SI_C_GROW_CHECKS), ("refill_past_band", kc.SI_C_PAST_BAND),
                    ("relax_held", kc.SI_C_HELD))
"""ControllerCounters field -> its column of the state rows."""


@dataclass
class BatchDecision:
    """What each world's next iteration uses, and what happened; arrays of length B."""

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
        """World w's scalar :class:`~warp_lattice.engine.controller.Decision`."""
        return Decision(float(self.l0[w]), float(self.pad_height[w]), RULES[self.rule[w]],
                        float(self.kick_sigma[w]), int(self.kick_seed[w]),
                        tuple(name for i, name in self.events if i == w))


def _settled_check(p) -> int:
    """Column CI_SETTLED_CHECK of controller parameters ``p`` (rule 12: off, every relax, the last only)."""
    if not p.refill_settled_check:
        return 0
    return int((kc.SETTLED_CHECK_LAST if p.refill_settled_check_last else kc.SETTLED_CHECK_EVERY).value)


def _rows(ctrls: Sequence[Controller], probes: Sequence[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(cf, ci, sf, si) of the Controllers (their parameters, scales, pad limits and current state); ``probes``: per
    world, whether its fill is probed."""
    b = len(ctrls)
    cf, ci = np.zeros((b, kc.CF_COLUMNS)), np.zeros((b, kc.CI_COLUMNS), dtype=np.int64)
    sf, si = np.zeros((b, kc.SF_COLUMNS)), np.zeros((b, kc.SI_COLUMNS), dtype=np.int64)
    for w, c in enumerate(ctrls):
        p, s = c.params, c.scale
        cf[w, [kc.CF_STEP, kc.CF_V_EPS, kc.CF_PAD_STEP, kc.CF_PAD_TOP, kc.CF_PAD_BOTTOM, kc.CF_RELAX_CAP,
               kc.CF_NET_LIMIT, kc.CF_GROWTH1, kc.CF_BREAK_MIN, kc.CF_BREAK_SPAN, kc.CF_KICK, kc.CF_KICK_GROWTH,
               kc.CF_KICK_MAX, kc.CF_FOLLOW, kc.CF_DEPTH, kc.CF_GROW_CAP, kc.CF_OVER]] = (
            s.l0_step, s.v_eps, s.pad_step, c.pad_top, c.pad_bottom, p.relax_l0_cap, p.jam_max_net_steps * s.l0_step,
            1.0 + p.refill_growth, p.breaker_min_steps, p.breaker_max_steps - p.breaker_min_steps, p.kick_fraction,
            p.kick_growth, p.kick_max_fraction, p.lower_follow_ratio, c.compression.depth, p.grow_refill_cap,
            p.relax_l0_over)
        ci[w, [kc.CI_ALLOW, kc.CI_COUNT, kc.CI_WINDOW, kc.CI_FLIPS, kc.CI_STALL, kc.CI_NO_PAD_EXPAND, kc.CI_LOCK,
               kc.CI_JAM_TRAVEL, kc.CI_REFILL, kc.CI_PROBE, kc.CI_LET_BE_LEVEL, kc.CI_STILL, kc.CI_PAST_BAND,
               kc.CI_STILL_BETWEEN, kc.CI_LET_BE_HOLDS, kc.CI_SETTLED_CHECK]] = (
            c.outlier_allowance, c.compression.count, p.jam_window, p.jam_min_flips,
            p.refill_stall_windows * p.jam_window, not p.expand_during_pad, p.lock_expansion_after_lowering,
            p.jam_during_pad_travel, p.refill, bool(probes[w]), p.jam_let_be_level, c.still_allowance,
            p.refill_past_band, c.still_allowance_between, p.let_be_holds_l0,
            _settled_check(p))
        sf[w, [kc.SF_L0, kc.SF_PAD, kc.SF_L0_BEFORE, kc.SF_TARGET, kc.SF_PEAK, kc.SF_WINDOW_L0, kc.SF_LOWER_FROM,
               kc.SF_GROW_FROM]] = (
            c.l0, c.pad, c.l0_before, c.refill_target, c.relax_peak, c._window_l0, c.lower_from, c.grow_refill_from)
        si[w, [kc.SI_PHASE, kc.SI_COMPRESSIONS, kc.SI_LOWERED, kc.SI_ITERATION, kc.SI_PEAK_IT, kc.SI_SETTLED,
               kc.SI_KICK_LEVEL, kc.SI_W_RAISES, kc.SI_W_LOWERS, kc.SI_W_BREAKERS, kc.SI_DRAWS, kc.SI_LOWER_ABOVE,
               kc.SI_LET_BE, kc.SI_LET_BE_LOW, kc.SI_W_ABOVE, kc.SI_W_BELOW, kc.SI_REFILL_ABOVE]] = (
            PHASE_CODES[Phase(c.phase)], c.compressions, c.lowered, c.iteration, c.relax_peak_iteration,
            c.refill_settled, c._kick_level, c._window_raises, c._window_lowers, c._window_breakers, c.draws,
            c.lower_from_above, c.let_be, c.let_be_below, c._window_above, c._window_below, c.refill_above)
        for name, col in _COUNTER_COLUMNS:
            si[w, col] = getattr(c.counters, name)
    return cf, ci, sf, si


class DeviceControl:
    """The controllers of B worlds as device rows, advanced by :meth:`update` once per iteration.

    Built from Controllers in any state (fresh, part-way, restored from a checkpoint, done); :meth:`sync_to` writes
    the state back into them. ``fill_probe(worlds)`` (a list of whether each fills) is asked for the refilled or
    growing worlds that are still, all of one update at once (None: every world fills, and no probe is asked);
    ``probes`` (default: all) the worlds it is asked for, the others taken as filled.
    """

    def __init__(self, controllers: Sequence[Controller], device,
                 fill_probe: Callable[[list[int]], list[bool]] | None = None, probes: Sequence[bool] | None = None):
        ctrls = tuple(controllers)
        if not ctrls:
            raise ValueError("DeviceControl needs at least one Controller")
        if len({id(c) for c in ctrls}) != len(ctrls):
            raise ValueError("the same Controller appears more than once")
        self.controllers = ctrls
        self.device = wp.get_device(device)
        self.fill_probe = fill_probe
        b = self.b = len(ctrls)
        if probes is None or fill_probe is None:
            probes = [fill_probe is not None] * b
        if len(probes) != b:
            raise ValueError(f"{b} controllers need {b} probe flags, got {len(probes)}")
        cf, ci, sf, si = _rows(ctrls, probes)
        d = self.device
        self.cf = wp.array(cf, dtype=wp.float64, device=d)
        """float64 (B, CF_COLUMNS): the constants."""
        self.ci = wp.array(ci, dtype=wp.int64, device=d)
        """int64 (B, CI_COLUMNS): the constants."""
        self.key = wp.array(np.array([c.key for c in ctrls], dtype=np.uint64), dtype=wp.uint64, device=d)
        """uint64 (B,): the draws' keys."""
        self.sf = wp.array(sf, dtype=wp.float64, device=d)
        """float64 (B, SF_COLUMNS): l0, pad, ... (scene units)."""
        self.si = wp.array(si, dtype=wp.int64, device=d)
        """int64 (B, SI_COLUMNS): phase, counters, this update's rule and events, ..."""
        self.kick = wp.zeros((b, 2), dtype=wp.float64, device=d)
        """float64 (B, 2): this update's kick sigma (scene units per iteration) and seed."""
        self.fills = wp.ones(b, dtype=wp.int32, device=d)
        """int32 (B,): the fill probe's answers (1: fills)."""
        self._copies = d.is_cuda
        """On the CPU the host reads the rows in place; from a GPU through pinned copies."""
        if self._copies:
            self._si_host = wp.zeros_like(self.si, device="cpu", pinned=True)
            self._sf_host = wp.zeros_like(self.sf, device="cpu", pinned=True)
            self._kick_host = wp.zeros_like(self.kick, device="cpu", pinned=True)
            self._fills_host = wp.ones(b, dtype=wp.int32, device="cpu", pinned=True)
        else:
            self._si_host, self._sf_host, self._kick_host, self._fills_host = self.si, self.sf, self.kick, self.fills
        self._si, self._sf, self._kick = self._si_host.numpy(), self._sf_host.numpy(), self._kick_host.numpy()
        self._fills = self._fills_host.numpy()
        self._all = wp.ones(b, dtype=wp.int32, device=d)
        """int32 (B,): every world (the mask of an iteration's update)."""
        self._filled = wp.ones(b, dtype=wp.int32, device=d)
        """int32 (B,): every world fills (the answer an iteration's update takes before the probe is asked)."""
        self._redo = wp.zeros(b, dtype=wp.int32, device=d)
        """int32 (B,): the worlds whose update is done again with the probe's answer."""
        self._redo_host = wp.zeros(b, dtype=wp.int32, device="cpu", pinned=self._copies)
        if fill_probe is not None:
            self._sf_saved, self._si_saved = wp.zeros_like(self.sf), wp.zeros_like(self.si)
        self._finish = wp.launch(kc.control_finish, b, inputs=[self.cf, self.ci, self.key, self._filled, self.sf,
                                                               self.si, self.kick, self._all], device=d,
                                 record_cmd=True)
        self._rules = None
        self._rules_key = None
        self._read()

    def _read(self) -> None:
        self.copy_rows()
        wp.synchronize_device(self.device)

    def copy_rows(self) -> None:
        """The rows the host reads, to its pinned buffers (no synchronisation; none on the CPU)."""
        if self._copies:
            for dev, host in ((self.si, self._si_host), (self.sf, self._sf_host), (self.kick, self._kick_host)):
                wp.copy(host, dev)

    def _rules_launch(self, stats: wp.array):
        """The recorded launch of the rules on this statistics array (recorded again for another array)."""
        key = stats.ptr
        if key != self._rules_key:
            self._rules = wp.launch(kc.control_rules, self.b, inputs=[self.cf, self.ci, self.key, stats, self.sf,
                                                                      self.si, self.kick, self._all],
                                    device=self.device, record_cmd=True)
            self._rules_key = key
        return self._rules

    def launch(self, stats: wp.array, copies: bool = True) -> None:
        """Issue one update on an iteration's statistics (``stats`` int32 (B, WS_COLUMNS), ``kernels/rows.py``) and
        the copies of its rows to the host, without synchronising: inside the iteration's graph, or before
        :meth:`decide`. The probe's answer is taken to be "fills" (the rows are saved first, for a redo)."""
        if self.fill_probe is not None:
            wp.copy(self._sf_saved, self.sf)
            wp.copy(self._si_saved, self.si)
        if self.device.is_capturing:  # a capture records the launches themselves
            self._update_launches(stats, self._filled, self._all)
        else:
            self._rules_launch(stats).launch()
            self._finish.launch()
        if copies:
            self.copy_rows()

    def _update_launches(self, stats: wp.array, fills: wp.array, mask: wp.array) -> None:
        """The rules and their finish for the worlds of ``mask``, with the probe's answers ``fills``."""
        d, b = self.device, self.b
        wp.launch(kc.control_rules, b, inputs=[self.cf, self.ci, self.key, stats, self.sf, self.si, self.kick, mask],
                  device=d)
        wp.launch(kc.control_finish, b, inputs=[self.cf, self.ci, self.key, fills, self.sf, self.si, self.kick, mask],
                  device=d)

    def decide(self, stats: wp.array) -> BatchDecision:
        """The decisions of the update :meth:`launch` issued, once it has run (after a synchronisation). Where a world
        asked the fill probe and its lattice does not fill the envelope, its update is done again with that answer."""
        if self.fill_probe is not None:
            asked = np.flatnonzero(self._si[:, kc.SI_PROBE])
            asked = asked.tolist()
            redo = [w for w, fills in zip(asked, self.fill_probe(asked) if asked else (), strict=True) if not fills]
            if redo:
                d, b = self.device, self.b
                mask = self._redo_host.numpy()
                mask[:] = 0
                mask[redo] = 1
                wp.copy(self._redo, self._redo_host)
                self._fills[:] = 1
                self._fills[redo] = 0
                if self._copies:
                    wp.copy(self.fills, self._fills_host)
                wp.launch(kc.control_restore, b, inputs=[self._redo, self._sf_saved, self._si_saved, self.sf,
                                                         self.si], device=d)
                self._update_launches(stats, self.fills, self._redo)
                self._read()
        si, sf, kick = self._si, self._sf, self._kick
        rule = si[:, kc.SI_RULE].astype(np.int8)
        events = []
        for w in np.flatnonzero(si[:, kc.SI_EVENTS]).tolist():
            bits = int(si[w, kc.SI_EVENTS])
            events.extend((w, name) for bit, name in EVENTS if bits & bit)
        return BatchDecision(sf[:, kc.SF_L0].copy(), sf[:, kc.SF_PAD].copy(), rule, kick[:, 0].copy(),
                             kick[:, 1].astype(np.int64), events)

    def update(self, stats: wp.array) -> BatchDecision:
        """Apply the rules to one iteration's statistics: ``stats`` int32 (B, WS_COLUMNS), the valence counts and the
        largest speed's float32 bits of each world (``kernels/rows.py``). :meth:`launch`, a synchronisation and
        :meth:`decide`."""
        self.launch(stats)
        wp.synchronize_device(self.device)
        return self.decide(stats)

    def sync_to(self) -> None:
        """Write each world's state into its Controller (Python numbers), so it reads, saves and updates on."""
        self._read()
        si, sf = self._si.tolist(), self._sf.tolist()
        for w, c in enumerate(self.controllers):
            r, f = si[w], sf[w]
            c.phase = PHASES[r[kc.SI_PHASE]]
            c.l0, c.pad, c.l0_before = f[kc.SF_L0], f[kc.SF_PAD], f[kc.SF_L0_BEFORE]
            c.refill_target, c.relax_peak, c._window_l0 = f[kc.SF_TARGET], f[kc.SF_PEAK], f[kc.SF_WINDOW_L0]
            c.compressions, c.lowered, c.iteration = r[kc.SI_COMPRESSIONS], bool(r[kc.SI_LOWERED]), r[kc.SI_ITERATION]
            c.relax_peak_iteration, c.refill_settled = r[kc.SI_PEAK_IT], bool(r[kc.SI_SETTLED])
            c._kick_level, c.draws = r[kc.SI_KICK_LEVEL], r[kc.SI_DRAWS]
            c.lower_from, c.lower_from_above, c.let_be = f[kc.SF_LOWER_FROM], r[kc.SI_LOWER_ABOVE], r[kc.SI_LET_BE]
            c.grow_refill_from, c.refill_above = f[kc.SF_GROW_FROM], r[kc.SI_REFILL_ABOVE]
            c.let_be_below, c._window_above, c._window_below = r[kc.SI_LET_BE_LOW], r[kc.SI_W_ABOVE], r[kc.SI_W_BELOW]
            c._window_raises, c._window_lowers, c._window_breakers = (
                r[kc.SI_W_RAISES], r[kc.SI_W_LOWERS], r[kc.SI_W_BREAKERS])
            c.counters = ControllerCounters(**{name: r[col] for name, col in _COUNTER_COLUMNS})

    def phase_of(self, w: int = 0) -> Phase:
        """World w's phase after the last update."""
        return PHASES[int(self._si[w, kc.SI_PHASE])]

    def phase_code_of(self, w: int = 0) -> int:
        """World w's phase code (into ``PHASES``) after the last update."""
        return int(self._si[w, kc.SI_PHASE])

    def l0_of(self, w: int = 0) -> float:
        """World w's l0 after the last update, scene units."""
        return float(self._sf[w, kc.SF_L0])

    def pad_of(self, w: int = 0) -> float:
        """World w's pad height after the last update, scene units."""
        return float(self._sf[w, kc.SF_PAD])

    def done_of(self, w: int = 0) -> bool:
        """Whether world w has finished (phase done)."""
        return int(self._si[w, kc.SI_PHASE]) == _DONE

    @property
    def done(self) -> np.ndarray:
        """bool[B]: the world has finished (phase done)."""
        return self._si[:, kc.SI_PHASE] == _DONE

    @property
    def l0(self) -> np.ndarray:
        """float64[B], scene units (a copy)."""
        return self._sf[:, kc.SF_L0].copy()

    @property
    def pad(self) -> np.ndarray:
        """float64[B], pad heights, scene units (a copy)."""
        return self._sf[:, kc.SF_PAD].copy()

    @property
    def phase(self) -> np.ndarray:
        """int8[B], codes into ``PHASES`` (a copy)."""
        return self._si[:, kc.SI_PHASE].astype(np.int8)

    @property
    def compressions(self) -> np.ndarray:
        """int64[B], compressions done (a copy)."""
        return self._si[:, kc.SI_COMPRESSIONS].copy()

    @property
    def iteration(self) -> np.ndarray:
        """int64[B], updates applied to each world (a copy)."""
        return self._si[:, kc.SI_ITERATION].copy()
