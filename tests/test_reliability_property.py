"""Property tests: random parameters and random primitive meshes (with random defects) at the validation layer and
at short runs. Either a clean LatticeError or a valid result, never another exception. Few examples, short runs."""

import math
import warnings

import numpy as np
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from warp_lattice import Lattice, simulate
from warp_lattice.errors import LatticeError
from warp_lattice.scene.envelope import validated_envelope
from warp_lattice.scene.params import Params, params_from_dict
from warp_lattice.scene.registry import Scene

SETTINGS = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])

anything = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                     st.text(max_size=5), st.lists(st.integers(), max_size=2))
numbers = st.one_of(st.integers(-5, 500), st.floats(-2.0, 50.0), st.sampled_from([math.nan, math.inf, -math.inf]))


def random_section(draw, cls_fields, keys):
    values = {}
    for key in draw(st.lists(st.sampled_from(keys), unique=True, max_size=4)):
        values[key] = draw(st.one_of(numbers, anything)) if draw(st.booleans()) else draw(numbers)
    return values


@st.composite
def scene_dicts(draw):
    data = {}
    for section, keys in (("simulation", ["nodes", "seed", "c_D", "damping", "attraction_ratio", "max_iterations",
                                          "edge_capacity_per_node", "force_pass", "verlet_skin"]),
                          ("controller", ["valence_min", "valence_max", "l0_step", "v_eps", "l0_start",
                                          "jam_window"]),
                          ("compression", ["count", "depth", "pad_step_ratio"]),
                          ("output", ["every"])):
        data[section] = random_section(draw, None, keys)
    if draw(st.integers(0, 9)) == 0:
        data[draw(st.sampled_from(["simulaton", "envelope", "extra"]))] = {"x": 1}
    return data


@SETTINGS
@given(scene_dicts())
def test_random_parameters_validate_or_fail_cleanly(data):
    try:
        p = params_from_dict(data)
    except LatticeError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    sim = p.simulation
    assert isinstance(sim.nodes, int) and sim.nodes >= 1 and 1 < sim.c_D < math.sqrt(2) and 0 < sim.damping <= 1
    assert p.controller.valence_min <= p.controller.valence_max
    assert all(math.isfinite(v) for section in p.to_dict().values() for v in section.values()
               if isinstance(v, float))


PRIMITIVES = {
    "box": lambda: trimesh.creation.box(extents=(1.0, 1.3, 0.7)),
    "icosphere": lambda: trimesh.creation.icosphere(subdivisions=2),
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.5, height=1.5, sections=16),
    "capsule": lambda: trimesh.creation.capsule(height=1.0, radius=0.4, count=[8, 8]),
    "cone": lambda: trimesh.creation.cone(radius=0.6, height=1.2, sections=12),
    "torus": lambda: trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=16,
                                            minor_sections=8),
    "annulus": lambda: trimesh.creation.annulus(r_min=0.3, r_max=0.8, height=0.5, sections=16),
}
DEFECTS = ("none", "drop_face", "flip_face", "invert", "duplicate_face", "nan_vertex", "degenerate", "second_shell",
           "overlapping_shell", "flatten")


@st.composite
def meshes(draw):
    mesh = PRIMITIVES[draw(st.sampled_from(sorted(PRIMITIVES)))]()
    v, f = np.asarray(mesh.vertices, float).copy(), np.asarray(mesh.faces).copy()
    v = v * 10.0 ** draw(st.floats(-6, 6))
    v = v + np.array(draw(st.tuples(*[st.floats(-3, 3)] * 3))) * np.ptp(v)
    defect = draw(st.sampled_from(DEFECTS))
    k = draw(st.integers(0, len(f) - 1))
    if defect == "drop_face":
        f = np.delete(f, k, axis=0)
    elif defect == "flip_face":
        f[k] = f[k][::-1]
    elif defect == "invert":
        f = f[:, ::-1]
    elif defect == "duplicate_face":
        f = np.vstack([f, f[k]])
    elif defect == "nan_vertex":
        v[f[k, 0]] = np.nan
    elif defect == "degenerate":
        f = np.vstack([f, [f[k, 0], f[k, 0], f[k, 1]]])
    elif defect in ("second_shell", "overlapping_shell"):
        shift = np.ptp(v, axis=0) * (3.0 if defect == "second_shell" else 0.37)
        f = np.vstack([f, f + len(v)])
        v = np.vstack([v, v + shift])
    elif defect == "flatten":
        v[:, 2] = v[0, 2]
    return trimesh.Trimesh(v, f, process=False), defect, draw(st.booleans())


@SETTINGS
@given(meshes())
def test_random_meshes_validate_or_fail_cleanly(case):
    mesh, defect, repair = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            env = validated_envelope(mesh, f"random:{defect}", repair=repair)
        except LatticeError as exc:
            assert str(exc) and "\n" not in str(exc)
            assert defect != "none" or "far from the origin" in str(exc) or "rescale" in str(exc), exc
            return
    assert env.volume > 0 and np.isfinite(env.vertices).all()
    assert env.to_trimesh().is_watertight and env.faces.dtype == np.int32


@st.composite
def short_runs(draw):
    mesh, defect, repair = draw(meshes())
    sim = {"nodes": draw(st.integers(1, 25)), "seed": draw(st.integers(0, 2**32)),
           "max_iterations": draw(st.integers(1, 200)), "c_D": draw(st.floats(1.01, 1.41)),
           "damping": draw(st.floats(0.05, 1.0)), "verlet_skin": draw(st.sampled_from([0.0, 0.25])),
           "edge_capacity_per_node": draw(st.sampled_from([0.01, 1.0, 8.0]))}
    controller = {"l0_step": draw(st.floats(1e-5, 0.05)), "l0_start": draw(st.floats(0.0, 0.5)),
                  "valence_min": draw(st.integers(0, 3))}  # runs of 1-3 nodes too (N <= valence_min: a clean error)
    return mesh, defect, repair, sim, controller, {"count": draw(st.integers(0, 3))}


@SETTINGS
@given(short_runs())
def test_short_runs_give_a_valid_lattice_or_a_clean_error(case):
    mesh, defect, repair, sim, controller, compression = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            params = Params().replace(simulation=sim, controller=controller, compression=compression,
                                      output={"every": 50})
            scene = Scene("random", params)
            scene.__dict__["envelope"] = validated_envelope(mesh, f"random:{defect}", repair=repair)
            result = simulate(scene, "cpu")
        except LatticeError as exc:
            assert str(exc) and "\n" not in str(exc)
            return
    lat: Lattice = result.final.lattice
    lo, hi = scene.envelope.bounds
    slack = 1e-4 * scene.envelope.scale
    # it ran to its limit, or converged, or ended with a lattice that does not fill its envelope (and says why)
    assert result.iterations == sim["max_iterations"] or result.converged or result.unfilled
    assert lat.n_nodes == sim["nodes"] and np.isfinite(lat.positions).all()
    assert (lat.positions >= lo - slack).all() and (lat.positions <= hi + slack).all()
    if lat.n_edges:
        assert lat.edges.min() >= 0 and lat.edges.max() < lat.n_nodes and (lat.edges[:, 0] < lat.edges[:, 1]).all()
    assert result.invariants["non_finite"] == 0 and result.invariants["escaped"] == 0
