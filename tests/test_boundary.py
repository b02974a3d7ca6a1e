"""The envelope and pad response (SPEC.md step 4): nodes never leave the volume, checked independently.

The independent inside test is NumPy: the generalized winding number (Van Oosterom-Strackee solid
angles) over the envelope's triangles, plus exact point-triangle distances (Ericson's closest point)
for the few nodes the winding number calls outside. A node that the response put on the surface has
a winding number anywhere in [0, 1] (its triangle's solid angle is singular there), so it counts as
outside only if it is also farther than 1e-4 L from the surface. NumPy distances rather than Warp's
``mesh_query_point_no_sign``: the check must not share the BVH and closest-point code under test.
"""

import numpy as np
import pytest
import warp as wp
from reference_controller import ReferenceController
from run_helpers import respond_to_boundary
from warp_lattice.kernels import boundary

from warp_lattice import load_scene
from warp_lattice.engine.draws import stream_key
from warp_lattice.engine.iteration import FEATURE_EPS, StepConstants, sample_inside
from warp_lattice.engine.state import LatticeState
from warp_lattice.engine.stepper import Stepper
from warp_lattice.scene.envelope import Envelope, primitive_envelope
from warp_lattice.scene.scale import run_scale

SCENES = ["cube", "tetrahedron", "sphere", "torus", "dumbbell"]


def winding_numbers(points, tri):
    """(P,) generalized winding numbers of points against (F, 3, 3) triangles."""
    out = np.empty(len(points))
    for s in range(0, len(points), 16):
        r = tri[None, :, :, :] - points[s : s + 16, None, None, :]
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la
               + np.einsum("pfi,pfi->pf", c, a) * lb)
        out[s : s + 16] = 2.0 * np.arctan2(num, den).sum(axis=1) / (4.0 * np.pi)
    return out


def closest_points(p, tri):
    """(F, 3) closest point to p on each of the (F, 3, 3) triangles (Ericson, Real-Time Collision Detection 5.1.5)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        e_ab = a + (d1 / (d1 - d3))[:, None] * ab
        e_ac = a + (d2 / (d2 - d6))[:, None] * ac
        e_bc = b + ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None] * (c - b)
        s = 1.0 / (va + vb + vc)
        face = a + (vb * s)[:, None] * ab + (vc * s)[:, None] * ac
    regions = [
        ((d1 <= 0) & (d2 <= 0), a),
        ((d3 >= 0) & (d4 <= d3), b),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), e_ab),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), e_ac),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), e_bc),
    ]
    out = face
    for cond, pt in reversed(regions):
        out = np.where(cond[:, None], pt, out)
    return out


def surface_distance(p, tri):
    return float(np.linalg.norm(closest_points(p, tri) - p, axis=1).min())


def closest_surface_point(p, tri):
    q = closest_points(p, tri)
    return q[np.argmin(np.linalg.norm(q - p, axis=1))]


class OutsideCheck:
    """Call once per iteration with all positions; returns the nodes outside by more than ``tol``.

    Exact, but cheap: a node last seen inside at distance d from the surface cannot have crossed it
    while its total displacement since then is below d (triangle inequality), so only the others are
    tested again. Distances use a bounding-ball cull of the triangles before the exact closest point.
    """

    def __init__(self, env, tol):
        self.tri = env.vertices[env.faces]
        self.centres = self.tri.mean(axis=1)
        self.radii = np.linalg.norm(self.tri - self.centres[:, None], axis=2).max(axis=1)
        self.tol = tol
        self.margin = None
        self.prev = None
        self.on_surface = 0
        """Nodes within tol of the surface at the last call."""

    def distances(self, pts):
        c = self.centres
        dc = np.sqrt(np.maximum((pts * pts).sum(1)[:, None] + (c * c).sum(1)[None] - 2.0 * pts @ c.T, 0.0))
        ub = dc.min(axis=1)
        out = np.empty(len(pts))
        for i, p in enumerate(pts):
            near = dc[i] - self.radii <= ub[i] + 1e-6 * self.tol  # the ball of a triangle contains it
            out[i] = np.linalg.norm(closest_points(p, self.tri[near]) - p, axis=1).min()
        return out

    def __call__(self, x):
        if self.prev is None:
            self.margin = np.full(len(x), -1.0)
        else:
            self.margin -= np.linalg.norm(x - self.prev, axis=1)
        self.prev = x.copy()
        todo = np.nonzero(self.margin <= 0)[0]
        d = self.distances(x[todo])
        self.on_surface = int((d <= self.tol).sum())
        self.margin[todo[d <= self.tol]] = -1.0
        far = todo[d > self.tol]
        w = winding_numbers(x[far], self.tri) if len(far) else np.zeros(0)
        self.margin[far] = d[d > self.tol]
        return far[w < 0.5].tolist()


def test_reference_geometry_is_right():
    """The independent check itself: winding numbers and distances of a unit box."""
    env = primitive_envelope("box", 2.0)
    tri = env.vertices[env.faces]
    w = winding_numbers(np.array([[0, 0, 0], [0.99, 0.5, -0.9], [1.01, 0, 0], [3, 3, 3]], float), tri)
    np.testing.assert_allclose(w, [1, 1, 0, 0], atol=1e-9)
    assert surface_distance(np.array([2.0, 2.0, 0.0]), tri) == pytest.approx(np.sqrt(2))
    assert surface_distance(np.array([0.0, 0.0, 0.5]), tri) == pytest.approx(0.5)
    np.testing.assert_allclose(closest_surface_point(np.array([3.0, 2.0, 1.5]), tri), [1, 1, 1])
    sphere = primitive_envelope("sphere", 1000.0)
    check = OutsideCheck(sphere, 0.1)
    dirs = np.random.default_rng(0).normal(size=(30, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    x = np.vstack([dirs * 300.0, sphere.vertices[:10], [[0.0, 0.0, 0.0]]])
    assert check(x) == [] and check.on_surface == 10
    x[:30] = dirs * 480.0  # a long move: the margin is spent, tested again
    assert check(x) == []
    x[3] = dirs[3] * 510.0
    x[40] = [0.0, 0.0, 501.0]
    assert check(x) == [3, 40]


def drive(scene, device, iterations, pad_at=None):
    """The loop of simulate.simulate (stepper + controller + kicks), yielding (iteration, state, pad)."""
    p = scene.params
    env, sim = scene.envelope, p.simulation
    scale = run_scale(p, env.volume)
    rng = np.random.default_rng(sim.seed)
    state = LatticeState(sample_inside(env, sim.nodes, rng, device, sim.winding_accuracy), device, 8 * sim.nodes)
    stepper = Stepper.one(state, env, StepConstants(sim.c_D, sim.attraction_ratio, sim.damping, sim.min_mean_valence,
                                                    sim.winding_accuracy, scale.spacing))
    lo, hi = env.bounds
    ctrl = ReferenceController(p.controller, p.compression, scale, pad_top=float(hi[2]),
                      pad_bottom=float(lo[2] + p.compression.depth * (hi[2] - lo[2])), key=stream_key(sim.seed))
    mean_valence = 0.0
    for it in range(1, iterations + 1):
        pad = ctrl.pad if pad_at is None else pad_at(it)
        stats = stepper.step_one(ctrl.l0, pad, mean_valence)
        mean_valence = 2.0 * stats.springs / sim.nodes
        d = ctrl.update(stats)
        if d.kick_sigma > 0:
            stepper.kick(d.kick_sigma, d.kick_seed)
        yield it, state, pad


@pytest.mark.parametrize("name", SCENES)
def test_no_node_ever_outside_the_envelope(device, name):
    n = 50
    # start l0 above the expected spacing: strong repulsion drives many nodes into the surface at once
    scene = load_scene(name).replace(simulation={"nodes": n, "seed": 1}, controller={"l0_start": 1.3 / n ** (1 / 3)})
    check = OutsideCheck(scene.envelope, 1e-4 * scene.envelope.scale)
    touched = 0
    for it, state, _ in drive(scene, device, 300):
        bad = check(state.positions())
        assert not bad, f"iteration {it}: nodes {bad} outside the {name} envelope"
        touched = max(touched, check.on_surface)
    assert touched >= 5, "the run never pushed nodes onto the surface: the test does not test the response"


@pytest.mark.parametrize("name", ["cube", "tetrahedron", "sphere"])
def test_pad_going_down_keeps_nodes_below_it_and_inside(device, name):
    n = 40
    scene = load_scene(name).replace(simulation={"nodes": n, "seed": 2}, controller={"l0_start": 1.2 / n ** (1 / 3)})
    env = scene.envelope
    tol = 1e-4 * env.scale
    check = OutsideCheck(env, tol)
    lo, hi = env.bounds[:, 2]

    def pad_at(it):  # down to half the height in 150 iterations, then hold
        return hi - min(it, 150) / 150 * 0.5 * (hi - lo)

    on_pad = 0
    for it, state, pad in drive(scene, device, 250, pad_at):
        x = state.positions()
        assert x[:, 2].max() <= pad + tol, f"iteration {it}: a node {x[:, 2].max() - pad:.3g} above the pad"
        assert not check(x), f"iteration {it}: a node outside the envelope"
        on_pad = max(on_pad, int((x[:, 2] >= pad - tol).sum()))
    assert on_pad >= 3


# --- the tetrahedron's sharp edges and corners (Warp issue 1836: the normal-based sign fails there) ---


def tetrahedron():
    env = load_scene("tetrahedron").envelope
    v, f = env.vertices, env.faces
    centroid = v.mean(axis=0)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    offsets = (normals * v[f[:, 0]]).sum(1)
    assert ((normals @ centroid - offsets) < 0).all(), "faces must be wound outward"
    return env, normals, offsets


def near_features(env, normals, offsets, eps, rng):
    """Points within eps of the tetrahedron's vertices and edges, each with its exact side (convexity)."""
    v = env.vertices
    features = [v[i] for i in range(4)]
    features += [(1 - s) * v[i] + s * v[j] for i in range(4) for j in range(i + 1, 4) for s in (0.02, 0.5, 0.98)]
    pts = []
    for q in features:
        out_dir = q - v.mean(axis=0)
        pts.append(q + eps * out_dir / np.linalg.norm(out_dir))
        pts.append(q - eps * out_dir / np.linalg.norm(out_dir))
        # along the planes of the faces beyond an edge: the cases the normal-based sign gets wrong
        for nrm in normals[np.abs(normals @ q - offsets) < 1e-6]:
            for other in normals[np.abs(normals @ q - offsets) < 1e-6]:
                tangent = other - (other @ nrm) * nrm
                if np.linalg.norm(tangent) > 1e-6:
                    pts.append(q + eps * tangent / np.linalg.norm(tangent))
        u = rng.normal(size=(12, 3))
        pts.extend(q + eps * u / np.linalg.norm(u, axis=1)[:, None])
    pts = np.asarray(pts, dtype=np.float32).astype(np.float64)
    signed = (pts @ normals.T - offsets).max(axis=1)  # > 0: outside (convex polytope)
    keep = np.abs(signed) > 0.05 * eps
    return pts[keep], signed[keep] > 0


SIGN_MODES = pytest.mark.parametrize("sign_mode", [0, 1], ids=["hybrid", "winding"])


def classify(env, pts, device, sign_mode=0):
    lo, hi = env.bounds
    inside = wp.zeros(len(pts), dtype=wp.int32, device=device)
    wp.launch(boundary.classify_inside, len(pts),
              inputs=[env.warp_mesh(device).id,
                      wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device),
                      float(4 * np.linalg.norm(hi - lo) + 1), FEATURE_EPS, 2.0, sign_mode], outputs=[inside],
              device=device)
    return inside.numpy().astype(bool)


@SIGN_MODES
@pytest.mark.parametrize("eps", [1e-3, 1e-1, 5.0])
def test_tetrahedron_classify_inside_near_edges_and_vertices(device, eps, sign_mode):
    env, normals, offsets = tetrahedron()
    pts, outside = near_features(env, normals, offsets, eps, np.random.default_rng(0))
    assert outside.sum() > 100 and (~outside).sum() > 50
    got_inside = classify(env, pts, device, sign_mode)
    wrong = np.nonzero(got_inside == outside)[0]
    assert not len(wrong), f"{len(wrong)}/{len(pts)} misclassified, e.g. {pts[wrong[:3]]} outside={outside[wrong[:3]]}"


@SIGN_MODES
def test_issue_1836_tetrahedron(device, sign_mode):
    """The corner tetrahedron of Warp issue 1836, where the normal-based sign calls points up to 2 units away
    inside (the first three points below are such points, found with ``mesh_query_point_sign_normal``)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    env = Envelope(v, np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]], np.int32))
    rng = np.random.default_rng(0)
    known = [[0.86508244, 1.8601683, 0.92088306], [0.7824974, 0.7536175, 1.727614], [1.8699118, 0.9305827, 0.8795901]]
    pts = np.vstack([known, rng.uniform(-1, 2, (20000, 3))]).astype(np.float32).astype(np.float64)
    inside = (pts >= 0).all(axis=1) & (pts.sum(axis=1) <= 1)
    margin = np.minimum(np.abs(pts).min(axis=1), np.abs(pts.sum(axis=1) - 1))
    keep = margin > 1e-5
    np.testing.assert_array_equal(classify(env, pts[keep], device, sign_mode), inside[keep])


def respond(env, x, v, device, pad_height=1e9, clearance=None, sign_mode=0, inset=0.0):
    xw = wp.array(x.astype(np.float32), dtype=wp.vec3, device=device)
    vw = wp.array(v.astype(np.float32), dtype=wp.vec3, device=device)
    cw = wp.array(np.zeros(len(x)) if clearance is None else clearance, dtype=wp.float32, device=device)
    respond_to_boundary(env, xw, vw, cw, device, pad_height, sign_mode, inset)
    return vw.numpy().astype(np.float64), cw.numpy().astype(np.float64)


@SIGN_MODES
def test_tetrahedron_response_stops_outside_moves_on_the_closest_surface_point(device, sign_mode):
    env, normals, offsets = tetrahedron()
    tri = env.vertices[env.faces]
    rng = np.random.default_rng(1)
    # targets beyond the vertices, the edges and the faces, reached from points just inside
    targets, outside = near_features(env, normals, offsets, 20.0, rng)
    targets = targets[outside]
    x = np.array([closest_surface_point(p, tri) for p in targets])
    x = x + 0.01 * (env.vertices.mean(axis=0) - x)  # 1% of the way to the centre: inside
    x = x.astype(np.float32).astype(np.float64)
    v = targets - x
    v_new, clearance = respond(env, x, v, device, sign_mode=sign_mode)
    landed = x + v_new
    want = np.array([closest_surface_point(p, tri) for p in targets.astype(np.float32).astype(np.float64)])
    np.testing.assert_allclose(landed, want, atol=2e-3)
    np.testing.assert_array_equal(clearance, 0.0)


def test_tetrahedron_response_leaves_inside_moves_alone(device):
    env, normals, offsets = tetrahedron()
    tri = env.vertices[env.faces]
    rng = np.random.default_rng(2)
    x = rng.uniform(-150, 150, (400, 3))
    target = x + rng.normal(scale=30.0, size=x.shape)
    inside = ((x @ normals.T - offsets).max(1) < -1) & ((target @ normals.T - offsets).max(1) < -1e-2)
    x, v = x[inside].astype(np.float32), (target - x)[inside].astype(np.float32)
    assert len(x) > 100
    v_new, clearance = respond(env, x.astype(np.float64), v.astype(np.float64), device)
    np.testing.assert_allclose(v_new, v, atol=1e-4)  # p - x in float32: v up to rounding
    # clearance is a lower bound of the distance to the surface of the new position
    dist = np.array([surface_distance(p, tri) for p in x.astype(np.float64) + v_new])
    assert (clearance > 0).all() and (clearance <= dist * (1 + 1e-4) + 1e-3).all()
    # a move shorter than the clearance skips the query; clearance shrinks by the step, v unchanged
    small = 0.1 * v_new * (clearance / np.linalg.norm(v_new, axis=1))[:, None]
    v2, c2 = respond(env, x + v_new, small, device, clearance=clearance.astype(np.float32))
    np.testing.assert_allclose(v2, small.astype(np.float32), atol=1e-4)
    np.testing.assert_allclose(c2, clearance - np.linalg.norm(small, axis=1), rtol=1e-4, atol=1e-3)


# --- the compression pad ---


def test_pad_stops_a_node_on_its_plane(device):
    env = primitive_envelope("box", 1000.0)
    rng = np.random.default_rng(4)
    x = rng.uniform(-400, 100, (200, 3))
    x[:, 2] = rng.uniform(-400, 150, 200)
    v = rng.uniform(-50, 50, (200, 3))
    v[:, 2] = rng.uniform(100, 300, 200)
    pad = 200.0
    v_new, _ = respond(env, x, v, device, pad_height=pad)
    end = x + v_new
    above = (x + v)[:, 2] > pad
    assert above.sum() > 50 and (~above).sum() > 20
    np.testing.assert_allclose(end[above, 2], pad, atol=1e-3)
    np.testing.assert_allclose(end[above, :2], (x + v)[above, :2], atol=1e-3)  # the pad moves along Z only
    np.testing.assert_allclose(v_new[~above], v[~above], atol=1e-3)


def test_pad_and_wall_together_give_the_edge(device):
    """A move above the pad and through a side wall ends on both: on the line where they meet."""
    env = primitive_envelope("box", 1000.0)
    x = np.array([[480.0, 0.0, 180.0], [-100.0, -470.0, 150.0]])
    v = np.array([[60.0, 10.0, 60.0], [5.0, -80.0, 100.0]])
    v_new, _ = respond(env, x, v, device, pad_height=200.0)
    np.testing.assert_allclose(x + v_new, [[500.0, 10.0, 200.0], [-95.0, -500.0, 200.0]], atol=1e-3)


def test_pad_pushes_a_node_out_of_the_tetrahedrons_top_corner(device):
    env, _, _ = tetrahedron()
    v = env.vertices
    top = v[np.argmax(v[:, 2])]
    x = (top + 0.001 * (v.mean(axis=0) - top))[None]
    pad = float(top[2] - 10.0)
    v_new, _ = respond(env, x, np.zeros_like(x), device, pad_height=pad)
    assert (x + v_new)[0, 2] <= pad + 1e-3  # got pad + 3.1: the mesh projection lifted it back


@SIGN_MODES
def test_a_node_flung_beyond_the_query_reach_comes_back(device, sign_mode):
    """A move that ends many diagonals outside: the response still finds the closest surface point (not left out)."""
    from warp_lattice.scene.envelope import primitive_envelope

    env = primitive_envelope("box", 1000.0)
    x = np.array([[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]])
    v = np.array([[3.0e4, 1000.0, 0.0], [-2.0e5, 0.0, 100.0]])
    dv, c = respond(env, x, v, device, sign_mode=sign_mode)
    p = x + dv
    np.testing.assert_allclose(p, [[500.0, 500.0, 0.0], [-500.0, 0.0, 100.0]], atol=1e-2)
    assert (c == 0.0).all()
