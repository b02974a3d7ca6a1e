"""Iterations resident on the device: many iterations of the stepper's worlds, and their controllers' updates, as one
loop of captured graphs (``wp.capture_while``), until something needs the host (``kernels/resident.py``).

The loop runs while every running world's next iteration is quiet: no event, end, probe or kick, its candidate list
still covers it, and the host's schedule (samples, checks, progress, limits: the loop's ``due``) not reached. The
host then reads the rows back once and goes on as if it had driven each iteration itself: the same kernels in the
same order, the same lattices bit for bit. On CUDA the loop is a conditional node of one graph (one launch and one
synchronisation for the whole run of iterations); where a capture cannot hold the loop (the CPU, an older CUDA
toolkit), ``wp.capture_while`` runs it from the host, replaying the captured iteration.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_lattice.kernels import resident as kr


class ResidentLoop:
    """The resident loop of a :class:`~warp_lattice.engine.stepper.Stepper` and its
    :class:`~warp_lattice.engine.control.DeviceControl` (the same worlds).

    ``contract``, ``ceiling``, ``rest`` (B,): each world's compression mode (True: the envelope contracts), and in
    that mode its fixed pad height and the controller's rest height (``Press``); the iteration's pad and inset follow
    from them as ``Press.heights`` gives them.
    """

    def __init__(self, stepper, control, contract: np.ndarray, ceiling: np.ndarray, rest: np.ndarray):
        self.stepper, self.control = stepper, control
        st, d, b = stepper, stepper.device, stepper.b
        rc = np.zeros((b, kr.RC_COLUMNS))
        rc[:, kr.RC_C_D], rc[:, kr.RC_RATIO], rc[:, kr.RC_MIN_MV] = st.c_D, st.ratio, st.min_mean_valence
        rc[:, kr.RC_DAMPING], rc[:, kr.RC_STRUT], rc[:, kr.RC_LOOK] = st.damping, st.geometry.strut_ratio, st.look_ahead
        rc[:, kr.RC_CONTRACT], rc[:, kr.RC_CEILING], rc[:, kr.RC_REST] = contract, ceiling, rest
        rc[:, kr.RC_NODES] = np.diff(st.start)
        rc[:, kr.RC_STRUT_FADE] = st.strut_fade
        self.rc = wp.array(rc, dtype=wp.float64, device=d)
        """float64 (B, RC_COLUMNS): the worlds' constants (kernels/resident.py)."""
        pinned = d.is_cuda

        def pair(shape, dtype):
            return (wp.zeros(shape, dtype=dtype, device="cpu", pinned=pinned), wp.zeros(shape, dtype=dtype, device=d))

        self._lists_host, self.lists = pair((b, kr.RL_COLUMNS), wp.float64)
        """float64 (B, RL_COLUMNS): the candidate lists' state while the loop runs."""
        self._mv_host, self.mean_valence = pair(b, wp.float64)
        """float64 (B,): each world's mean valence after its last iteration."""
        self._loop_host, self.loop = pair(kr.LOOP_COLUMNS, wp.int64)
        """int64 (LOOP_COLUMNS,): the iteration, the host's next due iteration, why the loop stopped."""
        self._go_host, self.go = pair(1, wp.int32)
        self._used_host, self.used = pair((b, kr.RU_COLUMNS), wp.float64)
        """float64 (B, RU_COLUMNS): what the last iteration used (l0, pad, inset, D, the phase before its update)."""
        self._views = tuple(a.numpy() for a in (self._lists_host, self._mv_host, self._loop_host, self._go_host,
                                                self._used_host))
        self.runs = 0
        """Resident runs of iterations so far (their iterations are counted per world by the caller)."""
        self._captured_loop = True
        """Whether the loop itself is captured (False once a capture could not hold it: the host drives it)."""

    def _iteration(self) -> None:
        """One iteration of every active world and its update, then what decides the next (the loop's body)."""
        st, c, b = self.stepper, self.control, self.stepper.b
        wp.launch(kr.world_inputs, b, inputs=[c.sf, c.si, self.mean_valence, self.rc, st.wf, self.used],
                  device=st.device)
        st.predict_kernels()
        st.forces_kernels()
        c.launch(st.stats, copies=False)
        wp.launch(kr.resident_next, b, inputs=[st.stats, c.sf, c.si, c.kick, self.rc, st.active, self.mean_valence,
                                               self.lists, self.loop, self.go], device=st.device)

    def _run(self, body) -> None:
        """The inputs to the device, the loop, and what the host reads back (no synchronisation)."""
        st = self.stepper
        for host, dev in ((self._lists_host, self.lists), (self._mv_host, self.mean_valence),
                          (self._loop_host, self.loop), (self._go_host, self.go)):
            wp.copy(dev, host)
        wp.capture_while(self.go, body)
        st.copy_stats()
        self.control.copy_rows()
        for host, dev in ((self._lists_host, self.lists), (self._mv_host, self.mean_valence),
                          (self._loop_host, self.loop), (self._used_host, self.used)):
            wp.copy(host, dev)

    def run(self, it: int, due: int, mean_valence: np.ndarray) -> tuple[int, int] | None:
        """Iterations it + 1, it + 2, ... until one needs the host (at ``due`` at the latest), from the candidate
        lists' state and the worlds' mean valences; returns (the last iteration done, why the loop stopped:
        ``STOP_*`` bits), or None where the stepper has no graphs (nothing ran). The stepper's statistics, lists and
        thresholds and the controllers' rows are then as after that iteration; read the decisions with
        ``control.decide``."""
        st = self.stepper
        st.control = self.control  # (the stepper's graphs are those of this controller's worlds)
        body = st.graph_of("resident_body", self._iteration) if st.graph else None
        if body is None:
            return None
        lists, mv, loop, go, used = self._views
        c = st.lists
        lists[:, kr.RL_VALID] = c.valid
        lists[:, kr.RL_THRESHOLD], lists[:, kr.RL_SKIN], lists[:, kr.RL_DRIFT] = c.threshold, c.skin, c.drift
        lists[:, kr.RL_S_LAST], lists[:, kr.RL_S_PREV] = c.speeds
        mv[:] = mean_valence
        loop[:] = (it, due, 0)
        go[0] = 1
        outer = st.graph_of("resident", lambda: self._run(body), essential=False) if self._captured_loop else None
        if outer is None:  # the capture cannot hold the loop here: the host drives it
            self._captured_loop = False
            self._run(body)
        else:
            wp.capture_launch(outer)
        wp.synchronize_device(st.device)
        c.drift = lists[:, kr.RL_DRIFT].copy()
        c.speeds = (lists[:, kr.RL_S_LAST].copy(), lists[:, kr.RL_S_PREV].copy())
        c.rebuilt = np.zeros(st.b, dtype=bool)
        st.threshold = used[:, kr.RU_THRESHOLD].copy()
        self.runs += 1
        return int(loop[kr.LOOP_IT]), int(loop[kr.LOOP_STOP])

    @property
    def used_now(self) -> np.ndarray:
        """(B, RU_COLUMNS) float64: what the last iteration of the last run used (a view)."""
        return self._views[4]

    @property
    def mean_valence_now(self) -> np.ndarray:
        """(B,) float64: the worlds' mean valences after the last run (a view)."""
        return self._views[1]
