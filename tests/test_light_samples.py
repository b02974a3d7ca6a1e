"""Samples measured on the device: a log row whose lattice no recorder reads is summed where the lattice is
(kernels/measures.py) and its lattice stays there, read back only where the outputs need it (a fault's last sample).
The sums are the host's measurements of the same lattice; the run is the same run."""

import numpy as np
import pytest
from run_helpers import after_iteration, cube

from warp_lattice import load_scene, simulate
from warp_lattice.analysis.basic import basic_measurements
from warp_lattice.engine.iteration import StepConstants, sample_inside
from warp_lattice.engine.result import Recorder
from warp_lattice.engine.stepper import Stepper, WorldSpec
from warp_lattice.errors import InvariantError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import primitive_envelope

BOX = primitive_envelope("box", 1000.0)
SPHERE = primitive_envelope("sphere", 500.0)


class Reads(Recorder):
    """A recorder that reads every sample's lattice (so every sample comes with it)."""

    def __init__(self):
        self.lattices = []

    def sample(self, snapshot):
        self.lattices.append(snapshot.lattice)


class Skims(Reads):
    wants_lattices = False


def _constants(n, envelope):
    return StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, envelope.volume ** (1 / 3) / n ** (1 / 3))


def same_measures(got: dict, want: dict):
    """Equal, the lengths up to the fixed-point sums (a length to 2.4e-10 D: 1e-9 of the mean length)."""
    assert got.keys() == want.keys()
    close = {"mean_length": 1e-9 * want["mean_length"], "mean_abs_deviation": 1e-9 * want["mean_length"],
             "mean_abs_deviation_pct": 1e-7}
    for k, v in want.items():
        if isinstance(v, float):
            assert got[k] == pytest.approx(v, rel=1e-12, abs=close.get(k, 0.0)), k
        else:
            assert got[k] == v, k


def test_the_device_sums_are_the_lattices_measures(device):
    """Four worlds (a box, a sphere, a torus whose struts are tested against its hole, a finished one): the
    measures of any set of them are those of their lattices on the host; the copy kept is their lattice."""
    torus = load_scene("torus").envelope
    rng = np.random.default_rng(3)
    envs = [(BOX, 60), (SPHERE, 45), (torus, 150), (BOX, 30)]
    specs = [WorldSpec(sample_inside(env, n, rng, device), env, _constants(n, env)) for env, n in envs]
    st = Stepper(specs, device, edge_capacity=50)  # too small: the views regrow it
    assert st.geometry.strut_tests
    l0 = np.array([_constants(n, env).spacing * 1.6 for env, n in envs])
    pad = np.array([env.bounds[1][2] for env, _ in envs])
    for _ in range(100):
        st.step(l0, pad, np.zeros(4))
    st.finish(3)
    xs, es = st.positions(), st.springs_now()
    for worlds in ([0, 1, 2], [2], [1, 3], [0, 2, 1, 3]):
        got = st.strut_measures(worlds)
        assert sorted(got) == sorted(w for w in worlds if w != 3)
        for w, m in got.items():
            want = basic_measurements(Lattice(xs[w], es[w]))
            assert want["springs"] > 20  # a lattice, not a few struts (the torus: 80 on the CPU, 60 on an H200)
            same_measures(m, want)
        st.keep(worlds)
        kx, ke = st.kept()
        for w in range(4):
            assert np.array_equal(kx[w], xs[w])
            assert np.array_equal(ke[w], es[w] if w in got else np.zeros((0, 2), np.int32)), (worlds, w)


@pytest.mark.parametrize("scene", ["cube", "arch"])
def test_a_run_whose_samples_stay_on_the_device_is_the_same_run(device, scene):
    """The same run with a recorder that reads every sample's lattice and with one that reads none: the same
    iterations, lattices and log (every row is summed on the device), the rows the host's measurements of the
    lattices read (up to the fixed-point sums), and only the last sample came with its lattice where none was read."""
    sc = load_scene(scene).replace(simulation={"nodes": 120, "max_iterations": 4000}, output={"every": 300})
    reads, skims = Reads(), Skims()
    a = simulate(sc, device, handle_signals=False, recorders=[reads])
    b = simulate(sc, device, handle_signals=False, recorders=[skims])
    assert a.iterations == b.iterations and len(a.log) == len(b.log) > 5 and a.log == b.log
    assert np.array_equal(a.final.lattice.positions, b.final.lattice.positions)
    assert np.array_equal(a.final.lattice.edges, b.final.lattice.edges)
    assert all(lat is not None for lat in reads.lattices)
    assert all(lat is None for lat in skims.lattices[:-1]) and skims.lattices[-1] is not None
    for row, lat in zip(a.log, reads.lattices, strict=True):
        same_measures({k: row[k] for k in basic_measurements(lat)}, basic_measurements(lat))


def test_a_fault_ends_with_the_last_sample_read_back(device, monkeypatch):
    """A NaN after iteration 3,250: the outputs end with the sample of iteration 3,000, which stayed on the device,
    the same lattice as where it was read at once."""
    results = []
    for recorders in ([Reads()], []):
        after_iteration(monkeypatch, 3250, lambda s: s.state.v.assign(np.full((s.state.n, 3), np.nan, np.float32)))
        with pytest.raises(InvariantError) as info:
            simulate(cube(n=40, iterations=6000, every=1000), device, handle_signals=False, recorders=recorders)
        results.append(info.value.result)
        monkeypatch.undo()
    a, b = results
    assert a.final.iteration == b.final.iteration == 3000
    assert np.array_equal(a.final.lattice.positions, b.final.lattice.positions)
    assert np.array_equal(a.final.lattice.edges, b.final.lattice.edges) and len(b.final.lattice.edges) > 40
