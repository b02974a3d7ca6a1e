"""Helpers shared by the tests that compare whole runs."""

import numpy as np

from warp_lattice import load_scene


def cube(n=30, iterations=3000, every=250, **simulation):
    """The built-in cube with ``n`` nodes, at most ``iterations`` iterations, a log row every ``every``."""
    return load_scene("cube").replace(simulation={"nodes": n, "max_iterations": iterations, **simulation},
                                      output={"every": every})


def same_result(a, b):
    """Two results are the same run: iterations, phase, rules, log, and every state's positions and springs."""
    assert a.iterations == b.iterations and a.phase == b.phase and a.counters == b.counters
    assert np.array_equal(a.final.lattice.positions, b.final.lattice.positions)
    assert np.array_equal(a.final.lattice.edges, b.final.lattice.edges)
    assert a.log == b.log and sorted(a.states) == sorted(b.states)
    for name in a.states:
        assert np.array_equal(a.states[name].lattice.positions, b.states[name].lattice.positions)
        assert np.array_equal(a.states[name].lattice.edges, b.states[name].lattice.edges)


def after_iteration(monkeypatch, at: int, fault) -> None:
    """Call ``fault(stepper)`` once ``at`` iterations are done, before that iteration's checks, whether the host
    stepped them one by one or a resident run did (then right after the run that passed ``at``; the run stops at
    every check, so the fault is found at the same check either way)."""
    from warp_lattice.engine.worlds import Worlds

    step, resident, done = Worlds.step, Worlds.run_resident, []

    def inject(self, it):
        if it is not None and it >= at and not done:
            done.append(it)
            fault(self.stepper)

    def stepped(self, it):
        step(self, it)
        inject(self, it)

    def ran(self, it, due):
        last = resident(self, it, due)
        inject(self, last)
        return last

    monkeypatch.setattr(Worlds, "step", stepped)
    monkeypatch.setattr(Worlds, "run_resident", ran)


def respond_to_boundary(env, xw, vw, cw, device, pad_height=1e9, sign_mode=0, inset=0.0):
    """Launch the boundary response (``kernels.boundary.respond_to_boundary``) of one world on the device arrays
    ``xw``, ``vw`` (updated) and ``cw`` (clearances, updated), with ``env``'s mesh, the pad and the inset."""
    import warp as wp
    from warp_lattice.kernels import boundary, rows

    from warp_lattice.engine.iteration import BOUNDARY_ROUNDS, FEATURE_EPS

    lo, hi = env.bounds
    diag = float(np.linalg.norm(hi - lo))
    wf = np.zeros((1, rows.WF_COLUMNS), np.float32)
    wf[0, rows.WF_PAD], wf[0, rows.WF_INSET] = pad_height, inset
    one = {"dtype": wp.float32, "device": device}
    wp.launch(boundary.respond_to_boundary, len(xw),
              inputs=[wp.array(np.array([env.warp_mesh(device).id], np.uint64), dtype=wp.uint64, device=device),
                      xw, vw, cw, wp.array(np.array([0, len(xw)], np.int32), dtype=wp.int32, device=device),
                      wp.ones(1, dtype=wp.int32, device=device), wp.array(wf, **one),
                      wp.array(np.array([4 * diag + 1], np.float32), **one),
                      wp.array(np.array([1e-6 * diag], np.float32), **one), wp.vec3(0.0, 0.0, 1.0), FEATURE_EPS, 2.0,
                      sign_mode, BOUNDARY_ROUNDS], device=device)
