"""Iterations resident on the device: many iterations of the stepper's worlds, their candidate lists' rebuilds and
their controllers' updates, as one loop of captured graphs (``wp.capture_while``), until something needs the host
(``kernels/resident.py``).

The loop runs while every running world's next iteration is quiet: no event, end, probe or kick, and the host's
schedule (samples, checks, progress, limits: the loop's ``due``) not reached. A list that may miss a pair is rebuilt
in the loop (a conditional branch: the cell grid, the candidates, the slot sort where it is due); one whose buffer
must grow stops the loop inside its iteration, which the host then ends. The host reads the rows back once and goes
on as if it had driven each iteration itself: the same kernels in the same order, the same lattices bit for bit. On
CUDA the loop is a conditional node of one graph (one launch and one synchronisation for the whole run of
iterations); where a capture cannot hold the loop, ``wp.capture_while`` runs it from the host, replaying the
captured iteration, and on a CUDA toolkit without conditional graph nodes there is no resident loop (the host
steps). Where a captured graph cannot replay a list rebuild (:func:`rebuilds_replay`), every rebuild stops the loop
inside its iteration and the host builds the list.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_lattice.kernels import resident as kr

_REPLAYS: dict[str, bool] = {}


def rebuilds_replay(device) -> bool:
    """Whether ``device`` replays a list rebuild's operations (a cell grid's launches, radix sort and memsets) inside
    a conditional branch of a captured loop as running them does (measured once per device on a small case: a
    capture that cannot hold them, or a replay that skips one, would leave stale candidates)."""
    from warp_lattice.engine.neighbours import CellGrid

    d = wp.get_device(device)
    if d.alias in _REPLAYS:
        return _REPLAYS[d.alias]
    n = 64
    first = np.random.default_rng(7).random((n, 3)).astype(np.float32) * 4.0

    def case():
        g = CellGrid(n, np.array([[0.0, 0.0, 0.0, 8.0, 8.0, 8.0]]), np.array([0.6]), d)
        arrays = (wp.array(first, dtype=wp.vec3, device=d), wp.zeros(1, dtype=wp.int32, device=d),
                  wp.zeros(1, dtype=wp.int32, device=d), wp.zeros(n, dtype=wp.int32, device=d),
                  wp.ones(1, dtype=wp.int32, device=d), wp.array([0, n], dtype=wp.int32, device=d))
        return g, arrays

    def body(g, arrays):
        p, k, flag, out, go, start = arrays
        wp.launch(kr.probe_move, n, inputs=[p, k, flag], device=d)

        def rebuild():
            g.build(p, start)
            wp.launch(kr.probe_count, n, inputs=[g.keys, g.order, g.cell_start, g.cell_end, out], device=d)

        wp.capture_if(flag, rebuild)
        wp.launch(kr.probe_next, 1, inputs=[k, go], device=d)

    try:
        eager = case()
        while eager[1][4].numpy()[0]:
            body(*eager)
        captured = case()
        wp.capture_begin(d)
        try:
            wp.capture_while(captured[1][4], lambda: body(*captured))
        finally:
            graph = wp.capture_end(d)
        wp.capture_launch(graph)
        wp.synchronize_device(d)
        want, got = eager[1][3].numpy(), captured[1][3].numpy()
        ok = bool(np.array_equal(want, got) and want.any())
    except Exception:  # a capture that cannot hold it: the host rebuilds
        ok = False
    _REPLAYS[d.alias] = ok
    return ok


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
        rc[:, kr.RC_SKIN], rc[:, kr.RC_HALF_SPACING] = st.verlet_skin, 0.5 * st.spacing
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
        """int64 (LOOP_COLUMNS,): the iteration, the host's next due iteration, why the loop stopped, the list builds
        and slot sorts so far."""
        self._go_host, self.go = pair(1, wp.int32)
        self._used_host, self.used = pair((b, kr.RU_COLUMNS), wp.float64)
        """float64 (B, RU_COLUMNS): what the last iteration used (l0, pad, inset, D, the phase before its update)."""
        self.build, self.reorder, self.ok = (wp.zeros(1, dtype=wp.int32, device=d) for _ in range(3))
        """int32 (1,) each: this iteration rebuilds lists, sorts the slots first, goes on past its lists."""
        self._plan_counts = wp.zeros(2, dtype=wp.int32, device=d)
        self._plan_widest = wp.zeros(1, dtype=wp.float64, device=d)
        """The rebuild test's running and rebuilding worlds and widest sort cell (``list_need``; ``list_plan`` clears
        them)."""
        self._conditional = not d.is_cuda or wp.is_conditional_graph_supported()
        """Whether the device's graphs hold conditional nodes (the loop and its branches)."""
        self.rebuild_here = rebuilds_replay(d)
        """Whether the loop rebuilds the lists itself (:func:`rebuilds_replay`); else a rebuild stops it."""
        self._views = tuple(a.numpy() for a in (self._lists_host, self._mv_host, self._loop_host, self._go_host,
                                                self._used_host))
        self.runs = 0
        """Resident runs of iterations so far (their iterations are counted per world by the caller)."""
        self._captured_loop = True
        """Whether the loop itself is captured (False once a capture could not hold it: the host drives it)."""

    def _iteration(self) -> None:
        """One iteration of every active world (its lists rebuilt where they may miss a pair) and its update, then
        what decides the next (the loop's body)."""
        st, c, b = self.stepper, self.control, self.stepper.b
        lists = st.lists
        wp.launch(kr.world_inputs, b, inputs=[c.sf, c.si, self.mean_valence, self.rc, st.wf, self.used],
                  device=st.device)
        st.predict_kernels()
        here = int(self.rebuild_here)
        wp.launch(kr.list_need, b, inputs=[c.sf, self.rc, st.active, self.lists, here, lists.rebuild, lists.radius,
                                           self._plan_counts, self._plan_widest], device=st.device)
        wp.launch(kr.list_plan, 1, inputs=[self._plan_counts, self._plan_widest, b, here, lists.reorder_every,
                                           self.loop, self.build, self.reorder, self.ok, self.go,
                                           *(float(e) for e in lists.extent), lists.sort_inv_cell, lists.sort_dims],
                  device=st.device)
        if self.rebuild_here:
            wp.capture_if(self.reorder, lists.sort_slots)
            wp.capture_if(self.build, self._rebuild)
        wp.capture_if(self.ok, self._rest)

    def _rebuild(self) -> None:
        """The marked worlds' lists from a new grid; their state, or the stop where the buffer is outgrown."""
        st = self.stepper
        st.lists.build_grid()
        st.lists.search()
        wp.launch(kr.list_built, st.b, inputs=[st.state.candidate_overflow, st.lists.rebuild, self.lists,
                                               self.reorder, self.loop, self.ok, self.go], device=st.device)

    def _rest(self) -> None:
        """The iteration past its lists: springs, forces, boundary, move, the update, what decides the next."""
        st, c = self.stepper, self.control
        st.forces_kernels()
        c.launch(st.stats, copies=False)
        wp.launch(kr.resident_next, st.b, inputs=[st.stats, c.si, c.kick, self.rc, st.active, self.mean_valence,
                                                  self.lists, st.lists.rebuild, self.loop, self.go], device=st.device)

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

    def _graphs(self):
        """(the captured iteration, the captured loop or None where a capture cannot hold it). Where a capture
        cannot hold the rebuild's branches (the probe passed, this case's arrays did not), the loop goes on without
        them: every rebuild stops it."""
        st = self.stepper
        while True:
            body = st.graph_of("resident_body", self._iteration, essential=not self.rebuild_here)
            outer = (st.graph_of("resident", lambda: self._run(self._iteration), essential=False)
                     if self._captured_loop and body is not None else None)
            if self.rebuild_here and (body is None or outer is None):
                self._without_rebuild()
                continue
            return body, outer

    def _without_rebuild(self) -> None:
        """From now on every rebuild stops the loop (the host builds the list): the graphs that held the rebuild's
        branches are dropped, to be captured again without them."""
        self.rebuild_here = False
        self.stepper.drop_graphs("resident_body", "resident")

    def run(self, it: int, due: int, mean_valence: np.ndarray) -> tuple[int, int] | None:
        """Iterations it + 1, it + 2, ... until one needs the host (at ``due`` at the latest), from the candidate
        lists' state and the worlds' mean valences; returns (the last iteration done, why the loop stopped:
        ``STOP_*`` bits), or None where the stepper has no graphs or the device no conditional graph nodes (nothing
        ran). The stepper's statistics, lists and
        thresholds and the controllers' rows are then as after that iteration; read the decisions with
        ``control.decide``. After a ``STOP_LIST`` the next iteration's temporary positions are made and its lists
        need the host: end it with the stepper's ``predicted`` step."""
        st = self.stepper
        st.control = self.control  # (the stepper's graphs are those of this controller's worlds)
        c = st.lists
        if st.state.candidate_slots == 0:  # (before the first build: the graphs hold the buffer's address)
            st.state.grow_candidates(32)
        if c.reorder_every:
            c.sorter  # noqa: B018 (its scratch arrays made outside the capture)
        if not st.graph or not self._conditional:
            return None
        body, outer = self._graphs()
        if body is None:
            return None
        lists, mv, loop, go, used = self._views
        lists[:, kr.RL_VALID] = c.valid
        lists[:, kr.RL_THRESHOLD], lists[:, kr.RL_SKIN], lists[:, kr.RL_DRIFT] = c.threshold, c.skin, c.drift
        lists[:, kr.RL_S_LAST], lists[:, kr.RL_S_PREV] = c.speeds
        mv[:] = mean_valence
        loop[:] = (it, due, 0, c.builds, c.reorders)
        go[0] = 1
        if outer is None:  # the capture cannot hold the loop here: the host drives it
            self._captured_loop = False
            self._run(body)
        else:
            try:
                wp.capture_launch(outer)  # (a CUDA graph is instantiated at its first launch: where that fails,
            except RuntimeError:  # nothing ran; the loop goes on without the rebuild's branches, or host-driven)
                if self.rebuild_here:
                    self._without_rebuild()
                    return self.run(it, due, mean_valence)
                self._captured_loop = False
                st.drop_graphs("resident")
                self._run(body)
        wp.synchronize_device(st.device)
        c.valid = lists[:, kr.RL_VALID] > 0.0
        c.threshold, c.skin = lists[:, kr.RL_THRESHOLD].copy(), lists[:, kr.RL_SKIN].copy()
        c.drift = lists[:, kr.RL_DRIFT].copy()
        c.speeds = (lists[:, kr.RL_S_LAST].copy(), lists[:, kr.RL_S_PREV].copy())
        c.rebuilt = np.zeros(st.b, dtype=bool)
        c.builds, c.reorders = int(loop[kr.LOOP_BUILDS]), int(loop[kr.LOOP_REORDERS])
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
