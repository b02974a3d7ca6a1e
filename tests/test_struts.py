"""Struts stay inside: the spring passes' segment test against a brute-force reference on concave envelopes.

The reference is the exact signed distance of the L-prism (a union of two boxes) and of the box with a cavity (a
box less a box), in NumPy, sampled densely along each segment: an algorithm that shares nothing with the kernel's
ray casts and clearance bounds.
"""

import numpy as np
import pytest
import warp as wp
from warp_lattice.kernels import forces, rows, struts

from warp_lattice.analysis.considerations import sample_surface
from warp_lattice.analysis.fill import interior_samples
from warp_lattice.engine.iteration import FEATURE_EPS
from warp_lattice.scene.registry import load_scene

wp.set_module_options({"enable_backward": False, "max_unroll": 1})  # as kernels/struts.py builds the strut test


def box_sd(p, lo, hi):
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    q = np.abs(p - c) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def lprism_sd(p):
    shift = np.array([500.0, 200.0, 500.0])  # the mesh is centred on its bounding box
    a = box_sd(p + shift, np.array([0.0, 0, 0]), np.array([1000.0, 400, 400]))
    b = box_sd(p + shift, np.array([0.0, 0, 400]), np.array([400.0, 400, 1000]))
    return np.minimum(a, b)


def cavity_sd(p):
    outer = box_sd(p, np.full(3, -500.0), np.full(3, 500.0))
    inner = box_sd(p, np.full(3, -200.0), np.full(3, 200.0))
    return np.maximum(outer, -inner)


def torus_sd(p):
    """The smooth torus the mesh approximates (major radius 1000/3, minor 1000/6): its 64 x 32 facets lie within
    about 1.2 units of it (the slack of the test on the torus)."""
    ring = np.linalg.norm(p[..., :2], axis=-1) - 1000.0 / 3.0
    return np.hypot(ring, p[..., 2]) - 1000.0 / 6.0


def arch_sd(p):
    """The arch: a block 1000 x 400 x 600 less a tunnel 400 wide and 300 high under it, through its depth (y)."""
    block = box_sd(p, np.array([-500.0, -200, -300]), np.array([500.0, 200, 300]))
    tunnel = box_sd(p, np.array([-200.0, -300, -400]), np.array([200.0, 300, 0]))
    return np.maximum(block, -tunnel)


SHAPES = {"lprism": lprism_sd, "cavity": cavity_sd, "torus": torus_sd}
SLACK = {"torus": 1.5}
"""How far the reference may stand from the mesh (units): a smooth surface against its facets."""


@wp.kernel
def decide(mesh: wp.uint64, t: wp.array(dtype=wp.vec3), reach: wp.array(dtype=wp.float32),
           concave_reach: wp.array(dtype=wp.float32), speed: wp.array(dtype=wp.float32), tolerance: float,
           concave_max: float, max_dist: float, inside: wp.array(dtype=wp.int32)):
    k = wp.tid()
    ok = struts.strut_inside(mesh, t, reach, concave_reach, speed, 2 * k, 2 * k + 1, tolerance, concave_max, max_dist,
                             FEATURE_EPS, 2.0, 0)
    inside[k] = wp.where(ok, 1, 0)


def pairs_in(env, count, length, rng):
    """(2 count, 3) endpoints, each pair at most ``length`` apart: points on the surface, inside, and on the part
    of the surface near the notch or the cavity (where segments can leave)."""
    surface = sample_surface(env, 4 * count, int(rng.integers(1 << 30)))
    interior = interior_samples(env, 4 * count, int(rng.integers(1 << 30)))
    v, f = env.concave_region(length)
    w = rng.dirichlet(np.ones(3), size=4 * count)
    near = np.einsum("kj,kji->ki", w, v[f[rng.integers(len(f), size=4 * count)]])
    pool = np.concatenate([surface, interior, near, near])
    a = pool[rng.integers(len(pool), size=8 * count)]
    b = pool[rng.integers(len(pool), size=8 * count)]
    near = np.linalg.norm(a - b, axis=1) <= length
    a, b = a[near][:count], b[near][:count]
    out = np.empty((2 * len(a), 3))
    out[0::2], out[1::2] = a, b
    return out


def kernel_decisions(env, t, tolerance, device, reach=None, concave_reach=None, concave_max=0.0):
    n = len(t)
    zeros = np.zeros(n, np.float32)
    inside = wp.zeros(n // 2, dtype=wp.int32, device=device)
    wp.launch(decide, n // 2, inputs=[env.warp_mesh(device).id, wp.array(t.astype(np.float32), dtype=wp.vec3,
                                                                           device=device),
                                      wp.array(zeros if reach is None else reach, dtype=wp.float32, device=device),
                                      wp.array(zeros if concave_reach is None else concave_reach, dtype=wp.float32,
                                               device=device),
                                      wp.array(zeros, dtype=wp.float32, device=device),
                                      float(tolerance), float(concave_max), 1e5], outputs=[inside], device=device)
    return inside.numpy().astype(bool)


def reference_depth(sd, t):
    a, b = t[0::2], t[1::2]
    w = np.linspace(0.0, 1.0, 2001)[None, :, None]
    return sd(a[:, None, :] + w * (b - a)[:, None, :]).max(axis=1)


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_segment_test_agrees_with_a_dense_exact_reference(device, shape):
    env = load_scene(shape).envelope
    rng = np.random.default_rng(3)
    t = pairs_in(env, 3000, 300.0, rng).astype(np.float32).astype(np.float64)
    tolerance = 5.0
    inside = kernel_decisions(env, t, tolerance, device)
    depth = reference_depth(SHAPES[shape], t)
    cut = ~inside
    slack = SLACK.get(shape, 0.0)
    assert cut.sum() > 300, "the sample holds segments through the notch, the cavity or the hole"
    assert (depth[cut] > tolerance - slack).all(), "a segment is cut only where it leaves by more than the tolerance"
    # the kept ones: at most the tolerance outside, up to what 5 depth samples of a part outside can miss
    assert depth[inside].max() <= 2.0 * tolerance + slack
    assert np.mean(depth[inside] > tolerance + slack) < 0.02


@pytest.mark.parametrize("offset", [0.0, -1e-5, 1e-5, -1e-3, 1e-3, -0.03, 0.03])
def test_a_strut_along_a_face_across_an_opening_is_cut(device, offset):
    """Nodes pressed on one planar face (the arch's front, arch-shaped): a strut between two of them lies in the
    face's plane, so its midpoint is on the surface (a hair outside or inside in float32), and the strut crosses
    the tunnel's opening beside the roof. Where the reference says it leaves by more than the tolerance it is cut,
    whichever side of the surface the midpoint rounds to: the plane is moved by ``offset`` either way (a CUDA
    device rounds otherwise than the CPU; casts along the face from a midpoint a hair in front of it missed the
    tunnel's walls, and 5 samples of the segment missed the opening)."""
    env = load_scene("arch").envelope
    rng = np.random.default_rng(7)
    corners = np.array([[-200.0, 0.0], [200.0, 0.0]])  # (x, z) of the tunnel's top corners
    a = corners[rng.integers(2, size=20000)] + rng.uniform(-150.0, 150.0, (20000, 2))
    b = a + rng.uniform(-250.0, 250.0, (20000, 2))

    def on_face(q):  # the front face: the block's outline less the tunnel
        return (np.abs(q[:, 0]) <= 500) & (np.abs(q[:, 1]) <= 300) & ~((np.abs(q[:, 0]) < 200) & (q[:, 1] < 0))

    keep = on_face(a) & on_face(b)
    a, b = a[keep][:3000], b[keep][:3000]
    t = np.empty((2 * len(a), 3))
    for k, q in ((0, a), (1, b)):
        t[k::2] = np.stack([q[:, 0], np.full(len(q), -200.0 + offset), q[:, 1]], axis=1)
    tolerance = 5.0
    inside = kernel_decisions(env, t, tolerance, device)
    depth = reference_depth(arch_sd, t)
    assert (depth > 2 * tolerance).sum() > 100, "the sample holds struts across the opening"
    assert (depth[~inside] > tolerance).all()
    assert depth[inside].max() <= 2.0 * tolerance


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_the_reach_bounds_change_no_decision(device, shape):
    """The clearance and concave-region bounds only skip work: with them (as the spring passes have them) every
    decision is the full test's."""
    from warp_lattice.engine.iteration import CONCAVE_REACH

    env = load_scene(shape).envelope
    rng = np.random.default_rng(5)
    t = pairs_in(env, 2000, 300.0, rng).astype(np.float32).astype(np.float64)
    reach_max = CONCAVE_REACH * 300.0
    concave = env.concave_mesh(device, reach_max)
    assert concave is not None
    depth = -SHAPES[shape](t)  # the true clearance of each point, a valid lower bound
    reach = np.maximum(depth - 1e-3 - SLACK.get(shape, 0.0), 0.0).astype(np.float32)
    cr = wp.array(np.zeros(len(t), np.float32), dtype=wp.float32, device=device)
    wf = np.zeros((1, rows.WF_COLUMNS), np.float32)
    wf[0, rows.WF_THRESHOLD] = 400.0
    tw = wp.array(t.astype(np.float32), dtype=wp.vec3, device=device)
    one = {"dtype": wp.float32, "device": device}
    wp.launch(struts.strut_reach, len(t),
              inputs=[wp.array(np.array([concave.id], np.uint64), dtype=wp.uint64, device=device), tw,
                      wp.zeros(len(t), dtype=wp.vec3, device=device), tw, wp.array(reach, **one),
                      wp.array(np.array([0, len(t)], np.int32), dtype=wp.int32, device=device),
                      wp.ones(1, dtype=wp.int32, device=device), wp.array(wf, **one),
                      wp.array(np.array([reach_max], np.float32), **one), wp.zeros(len(t), **one), cr,
                      wp.zeros(len(t), **one)], device=device)
    full = kernel_decisions(env, t, 5.0, device)
    bounded = kernel_decisions(env, t, 5.0, device, reach=reach, concave_reach=cr.numpy(), concave_max=reach_max)
    assert np.array_equal(full, bounded)
    assert (cr.numpy() > 0).any()


def test_concave_region_is_empty_for_convex_shapes_and_covers_the_notch():
    for name in ("cube", "sphere", "cone", "capsule"):
        v, f = load_scene(name).envelope.concave_region(300.0)
        assert len(f) == 0
    v, f = load_scene("lprism").envelope.concave_region(300.0)
    centres = v[f].mean(axis=1)
    assert len(f) > 0
    # the pieces lie on the wing's top and the tower's inner wall, within reach of the inside edge
    edge = np.array([-100.0, -100.0])  # (x, z) of the inside edge in the centred mesh
    assert (np.linalg.norm(centres[:, [0, 2]] - edge, axis=1) <= 2 * 300.0).all()


def test_lists_of_any_skin_make_the_same_struts_in_a_concave_envelope(device):
    """A Verlet list with a skin and one rebuilt every iteration (skin 0; each pair tested once, by the lower node)
    make the same struts and valences in the L-prism from the same state, iteration after iteration of a run, and no
    strut leaves it (the reference, at the temporary positions)."""
    from warp_lattice.engine.iteration import StepConstants, sample_inside
    from warp_lattice.engine.state import LatticeState
    from warp_lattice.engine.stepper import Stepper

    env = load_scene("lprism").envelope
    n = 150
    pts = sample_inside(env, n, np.random.default_rng(4), device)
    spacing = env.scale / n ** (1 / 3)
    steppers = [Stepper.one(LatticeState(pts, device, 8 * n), env,
                            StepConstants(1.15, 0.025, 0.95, 1.0, 2.0, spacing), verlet_skin=skin, reorder_every=0)
                for skin in (0.25, 0.0)]
    assert steppers[0].geometry.strut_tests
    lead = steppers[0]
    l0, mv = 1.05 * spacing, 0.0
    cut_total = 0
    for _ in range(12):
        for other in steppers[1:]:  # the state the leader's iteration starts from
            for name in ("x", "v", "t", "clearance", "concave_reach"):
                getattr(other.state, name).assign(getattr(lead.state, name))
        stats = [s.step_one(l0, 1e9, mv) for s in steppers]
        springs = [s.springs_of_one() for s in steppers]
        for k in (1,):
            assert stats[k].springs == stats[0].springs
            np.testing.assert_array_equal(springs[k], springs[0])
            np.testing.assert_array_equal(steppers[k].state.valence.numpy(), lead.state.valence.numpy())
        mv = 2 * stats[0].springs / n
        t = lead.state.t.numpy().astype(np.float64)  # slot order = node order (no reordering)
        e = springs[0]
        speed = lead.state.speed.numpy()
        calm = (speed[e[:, 0]] <= 0.02 * l0) & (speed[e[:, 1]] <= 0.02 * l0)
        depth = reference_depth(lprism_sd, np.stack([t[e[:, 0]], t[e[:, 1]]], 1).reshape(-1, 3))
        # struts between nodes that move less than the tolerance stay within it (5 depth samples: twice at most);
        # the first iterations' fast nodes have temporary positions far outside, the response brings them back
        assert depth[calm].max(initial=0.0) <= 2 * 0.02 * l0
        within = np.linalg.norm(t[:, None] - t[None], axis=-1) <= 1.15 * l0
        cut_total += int(np.triu(within, 1).sum()) - len(e)
    assert cut_total > 0, "some pairs within D were cut"


@wp.kernel
def fade_cuts(mesh: wp.uint64, t: wp.array(dtype=wp.vec3), candidates: wp.array2d(dtype=wp.int32),
              count: wp.array(dtype=wp.int32), zeros: wp.array(dtype=wp.float32), threshold: float, tolerance: float,
              fade: float, cut: wp.array2d(dtype=wp.int8)):
    k = wp.tid()
    struts.flag_pairs(mesh, t, candidates, count, 2 * k, threshold, zeros, zeros, zeros, tolerance, fade, 0.0, 1e5,
                      FEATURE_EPS, 2.0, 0, cut)


def fade_of(env, t, tolerance, fade, device):
    """The cut (0-100) of each pair (2k, 2k + 1) of ``t`` by ``struts.flag_pairs`` (its fade ends ``fade`` x
    ``tolerance`` outside), as its two slots hold it."""
    n = len(t)
    partner = np.arange(n) ^ 1
    candidates = wp.array(partner[None, :].astype(np.int32), dtype=wp.int32, device=device)
    cut = wp.zeros((1, n), dtype=wp.int8, device=device)
    wp.launch(fade_cuts, n // 2, inputs=[env.warp_mesh(device).id, wp.array(t.astype(np.float32), dtype=wp.vec3,
                                                                             device=device),
                                         candidates, wp.full(n, 1, dtype=wp.int32, device=device),
                                         wp.zeros(n, dtype=wp.float32, device=device), 1e9, float(tolerance),
                                         float(fade * tolerance), cut], device=device)
    c = cut.numpy()[0].astype(int)
    np.testing.assert_array_equal(c[0::2], c[1::2])  # both ends of a pair hold its answer
    return c[0::2]


def notch_pairs(depths):
    """Pairs across the L-prism's notch (its concave edge at x = z = 400 of the unshifted prism, along y) whose
    segments pass ``depths`` outside at their midpoints (the deepest point: the notch's faces are at 45 degrees to
    them), each some 300 units long."""
    shift = np.array([500.0, 200.0, 500.0])
    h = 100.0 + 2.0 * np.asarray(depths)
    a = np.stack([400.0 + h, np.full_like(h, 200.0), np.full_like(h, 300.0)], 1) - shift
    b = np.stack([np.full_like(h, 300.0), np.full_like(h, 200.0), 400.0 + h], 1) - shift
    return np.stack([a, b], 1).reshape(-1, 3)


def test_a_strut_leaving_by_more_than_its_tolerance_loses_its_pull_in_proportion_to_its_depth(device):
    """strut_fade: a whole strut up to the tolerance outside, none from fade x tolerance on, linear between; on
    random segments against the exact signed distance, and along a sweep through the notch, where it changes in small
    steps; without a fade (1) the same sweep jumps from a whole strut to none."""
    env = load_scene("lprism").envelope
    tolerance, fade = 10.0, 2.0
    rng = np.random.default_rng(5)
    t = pairs_in(env, 3000, 300.0, rng).astype(np.float32).astype(np.float64)
    cut = fade_of(env, t, tolerance, fade, device)
    depth = reference_depth(lprism_sd, t)
    part = (cut > 0) & (cut < 100)
    assert part.sum() > 30 and (cut == 100).sum() > 300 and (cut == 0).sum() > 300
    assert (depth[cut == 100] >= fade * tolerance - 0.05).all(), "no pull only from fade x tolerance on (float32)"
    assert (depth[cut > 0] > tolerance - 0.05).all(), "a whole strut up to the tolerance"
    expect = np.clip((depth[part] - tolerance) / ((fade - 1) * tolerance), 0, 1)
    assert np.abs(cut[part] / 100 - expect).max() <= 0.01, "the segment's depth, rounded to 1 %"
    sweep = np.linspace(5.0, 30.0, 101)  # 0.25 units a step
    faded = fade_of(env, notch_pairs(sweep), tolerance, fade, device)
    assert faded[0] == 0 and faded[-1] == 100 and (np.diff(faded) >= 0).all()
    assert np.abs(np.diff(faded)).max() <= 4, "2.5 % of the pull per 0.25 units, with rounding"
    assert np.abs(faded / 100 - np.clip((sweep - 10.0) / 10.0, 0, 1)).max() <= 0.01
    plain = fade_of(env, notch_pairs(sweep), tolerance, 1.0, device)
    assert set(plain.tolist()) == {0, 100} and np.abs(np.diff(plain)).max() == 100


@wp.kernel
def pair_force(t: wp.array(dtype=wp.vec3), candidates: wp.array2d(dtype=wp.int32), count: wp.array(dtype=wp.int32),
               l0: float, threshold: float, cut: wp.array2d(dtype=wp.int8), out: wp.array(dtype=wp.vec3),
               degree: wp.array(dtype=wp.int32)):
    from_fixed_scale = wp.float64(1048576.0)
    deg, s = forces.candidate_forces(t, candidates, count, 0, l0, threshold, 1.0, 0.5, from_fixed_scale, 1, cut)
    out[0] = forces.from_fixed(s, from_fixed_scale)
    degree[0] = deg


@pytest.mark.parametrize("d", [80.0, 105.0, 120.0])
def test_a_fading_strut_pulls_in_part_and_pushes_in_full_and_counts_until_all_its_pull_is_gone(device, d):
    """The gather pass: a pair in part cut is a strut (valence) whose attraction is the rest of its pull; the
    repulsion below l0 is whole whatever the cut."""
    l0, threshold = 100.0, 115.0 * 1.1
    t = wp.array(np.array([[0.0, 0, 0], [d, 0, 0]], np.float32), dtype=wp.vec3, device=device)
    candidates = wp.array(np.array([[1, 0]], np.int32), dtype=wp.int32, device=device)
    count = wp.full(2, 1, dtype=wp.int32, device=device)
    got = {}
    for c in (0, 25, 50, 100):
        out, degree = wp.zeros(1, dtype=wp.vec3, device=device), wp.zeros(1, dtype=wp.int32, device=device)
        cut = wp.array(np.full((1, 2), c, np.int8), dtype=wp.int8, device=device)
        wp.launch(pair_force, 1, inputs=[t, candidates, count, l0, threshold, cut], outputs=[out, degree],
                  device=device)
        got[c] = (float(out.numpy()[0][0]), int(degree.numpy()[0]))
    assert [got[c][1] for c in (0, 25, 50)] == [1, 1, 1] and got[100][1] == 0
    if d < l0:  # the repulsion is whole
        assert got[0][0] == got[50][0] == got[100][0] < 0
    else:  # an attraction: 75 % and 50 % of it, none when all cut
        assert got[0][0] > 0 and got[100][0] == 0.0
        assert got[25][0] == pytest.approx(0.75 * got[0][0], rel=1e-5)
        assert got[50][0] == pytest.approx(0.5 * got[0][0], rel=1e-5)
