"""A linear-elastic, pin-jointed truss solve of a lattice (direct stiffness method, SciPy sparse).

Beyond the thesis (its section 5.3 asks for a finite-element check and for lateral,
wind-like loads): every strut is a pin-ended bar of Young's modulus ``E`` and area ``A``,
the nodes on the floor (within ``support_tolerance`` of the lowest Z) are pinned, and two
load cases are solved separately:

- ``self_weight``: each strut's weight ``density * A * length * g`` split half to each of
  its nodes, along -Z;
- ``lateral``: a uniform horizontal load along +X on every node, equal shares of a total
  of ``lateral_load`` times the total self-weight (default 1.0: the frame's own weight
  acting sideways, a deliberately severe "1 g" lateral case; the solve is linear, so any
  other magnitude scales the results). The shares on pinned nodes go straight into the
  supports.

Defaults: a steel scaffold tube, E = 210 GPa, outer diameter 48.3 mm, wall 3.2 mm, so
``A = pi/4 (48.3^2 - 41.9^2) mm^2 = 453.4 mm^2``; density 7850 kg/m^3, g = 9.81 m/s^2;
``meters_per_unit = 0.001`` (the thesis's 1000-cube is a 1 m cube).

A truss with zero-energy modes (a mechanism: the reduced stiffness matrix is singular,
e.g. the simple cubic lattice, which has no diagonals) is reported as
``mechanism: true`` with the number of modes, and no displacements or forces.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from warp_lattice.lattice import Lattice

STEEL_E = 210e9
"""Young's modulus of structural steel, Pa."""

STEEL_DENSITY = 7850.0
"""kg/m^3."""

GRAVITY = 9.81
"""m/s^2."""


def tube_area(outer_diameter: float, wall: float) -> float:
    """Cross-section area of a circular tube, in the units of its arguments squared."""
    inner = outer_diameter - 2.0 * wall
    return math.pi / 4.0 * (outer_diameter**2 - inner**2)


TUBE_AREA = tube_area(0.0483, 0.0032)
"""The default strut: a 48.3 x 3.2 mm steel scaffold tube, 4.534e-4 m^2."""

DENSE_RANK_LIMIT = 1500
"""Free degrees of freedom up to which the zero-energy modes of a mechanism are counted (dense eigenvalues)."""


def assemble_stiffness(positions: np.ndarray, edges: np.ndarray, ea: np.ndarray | float) -> sp.csr_matrix:
    """The (3N, 3N) global stiffness: ``EA/L (u u^T)`` blocks of every bar, COO-assembled.

    ``positions`` in metres, ``ea`` (E,) or scalar in newtons. A bar of zero length (two nodes at
    one point: the pad and two walls can stop two nodes on the same corner) has no axis: it adds
    no stiffness (see :func:`bar_axes`).
    """
    n = len(positions)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    i, j = edges[:, 0], edges[:, 1]
    u, kk = bar_axes(positions, edges, ea)
    b = kk[:, None, None] * u[:, :, None] * u[:, None, :]  # (E, 3, 3)
    ax = np.arange(3)
    di, dj = 3 * i[:, None] + ax, 3 * j[:, None] + ax  # (E, 3)
    rows, cols, data = [], [], []
    for ra, cb, sign in ((di, di, 1.0), (dj, dj, 1.0), (di, dj, -1.0), (dj, di, -1.0)):
        rows.append(np.broadcast_to(ra[:, :, None], b.shape).ravel())
        cols.append(np.broadcast_to(cb[:, None, :], b.shape).ravel())
        data.append((sign * b).ravel())
    k = sp.coo_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n))
    return k.tocsr()


def bar_axes(positions: np.ndarray, edges: np.ndarray, ea: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(unit vectors (E, 3) from end 0 to end 1, axial stiffnesses EA/L (E,) N/m); both 0 for a zero-length bar."""
    d = positions[edges[:, 1]] - positions[edges[:, 0]]
    length = np.linalg.norm(d, axis=1)
    ok = length > 0
    u = np.divide(d, length[:, None], out=np.zeros_like(d), where=ok[:, None])
    ea = np.broadcast_to(np.asarray(ea, dtype=np.float64), length.shape)
    kk = np.divide(ea, length, out=np.zeros_like(length), where=ok)
    return u, kk


def _scaled(k_ff: sp.csr_matrix) -> tuple[sp.csr_matrix, np.ndarray]:
    """Jacobi scaling ``S = D K D``, ``D = diag(K)^-1/2`` (1 where a DOF has no stiffness at all)."""
    diag = k_ff.diagonal()
    s = np.where(diag > 0, 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0)), 1.0)
    dm = sp.diags(s)
    return (dm @ k_ff @ dm).tocsc(), s


def zero_energy_modes(s_ff: sp.spmatrix, tolerance: float = 1e-10, dense_limit: int = DENSE_RANK_LIMIT):
    """Count the zero-energy modes of a Jacobi-scaled reduced stiffness; also return its factorisation.

    First an LU factorisation in symmetric mode with diagonal pivots (for a positive
    semi-definite matrix a pivot is at least the smallest eigenvalue, so all pivots above
    ``tolerance`` prove it non-singular). Where it fails or has tiny pivots, the modes are
    counted as the eigenvalues below ``tolerance`` times the largest (dense, up to
    ``dense_limit`` DOFs), else as the tiny pivots, or left unknown (``None``) when the
    factorisation failed outright. Returns ``(modes, lu)``, ``lu`` None for a mechanism.
    """
    m = s_ff.shape[0]
    if m == 0:
        return 0, None
    try:
        lu = spla.splu(s_ff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        pivots = np.abs(lu.U.diagonal())
        tiny = int(np.count_nonzero(~np.isfinite(pivots) | (pivots <= tolerance)))
    except RuntimeError:  # "Factor is exactly singular"
        lu, tiny = None, None
    if tiny == 0:
        return 0, lu
    if m <= dense_limit:
        w = np.linalg.eigvalsh(s_ff.toarray())
        modes = int(np.count_nonzero(w <= tolerance * max(float(w[-1]), 1e-300)))
        return max(modes, 1), None
    return tiny, None


def solve_pin_jointed(
    positions: np.ndarray,
    edges: np.ndarray,
    fixed: np.ndarray,
    loads: dict[str, np.ndarray],
    *,
    ea: np.ndarray | float,
    tolerance: float = 1e-10,
    dense_limit: int = DENSE_RANK_LIMIT,
) -> dict:
    """Solve a pin-jointed truss for several load cases.

    Args:
        positions: (N, 3) metres.
        edges: (E, 2) node indices.
        fixed: (N, 3) bool, True for a restrained degree of freedom.
        loads: case name -> (N, 3) nodal loads in newtons.
        ea: E * A per bar (or one value), newtons.
        tolerance: relative eigenvalue / pivot size below which a mode counts as zero-energy.
        dense_limit: free DOFs up to which a mechanism's modes are counted by dense eigenvalues.

    Returns:
        ``{"mechanism": bool, "zero_energy_modes": int | None, "free_dofs": int, name: case...}``
        where each case holds ``displacements`` (N, 3) m, ``axial_forces`` (E,) N (+ tension),
        ``reactions`` (N, 3) N and ``residual`` (relative), or ``None`` values for a mechanism.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    n = len(positions)
    k = assemble_stiffness(positions, edges, ea)
    free = ~np.asarray(fixed, dtype=bool).reshape(-1)
    k_ff = k[free][:, free]
    s_ff, s = _scaled(k_ff)
    modes, lu = zero_energy_modes(s_ff, tolerance, dense_limit)
    mechanism = lu is None and s_ff.shape[0] > 0
    out: dict = {"mechanism": mechanism, "zero_energy_modes": modes, "free_dofs": int(free.sum())}
    u_bar, kk = bar_axes(positions, edges, ea)
    for name, f in loads.items():
        f = np.asarray(f, dtype=np.float64).reshape(-1)
        if mechanism:
            out[name] = {"displacements": None, "axial_forces": None, "reactions": None, "residual": None}
            continue
        u = np.zeros(3 * n)
        if free.any():
            u[free] = s * lu.solve(s * f[free])
        r = k @ u - f
        fnorm = float(np.linalg.norm(f[free]))
        residual = float(np.linalg.norm(r[free]) / fnorm) if fnorm > 0 else float(np.linalg.norm(r[free]))
        reactions = np.where(free, 0.0, r).reshape(n, 3)
        disp = u.reshape(n, 3)
        axial = kk * np.einsum("ij,ij->i", u_bar, disp[edges[:, 1]] - disp[edges[:, 0]])
        out[name] = {"displacements": disp, "axial_forces": axial, "reactions": reactions, "residual": residual}
    return out


def floor_supports(lattice: Lattice, tolerance: float | None = None) -> np.ndarray:
    """(N,) bool: nodes within ``tolerance`` (scene units; default 1 % of the mean strut length) of the lowest Z.

    A generated lattice often has only one or two nodes that low: pinned alone they leave the frame
    free to turn about them. Where the nodes within the tolerance do not span a triangle, the next
    lowest nodes are added, in order of height, until they do (at least three, not on one line): the
    frame then stands on its lowest nodes, as the thesis's floor "at the lowest node" intends.
    """
    if lattice.n_nodes == 0:
        return np.zeros(0, dtype=bool)
    z = lattice.positions[:, 2]
    if tolerance is None:
        tolerance = 0.01 * float(lattice.lengths().mean()) if lattice.n_edges else 0.0
    supported = z <= z.min() + tolerance
    if _spans_triangle(lattice.positions[supported, :2]):
        return supported
    for i in np.argsort(z, kind="stable"):
        supported[i] = True
        if _spans_triangle(lattice.positions[supported, :2]):
            break
    return supported


def _spans_triangle(xy: np.ndarray) -> bool:
    """Whether the (k, 2) points are at least three, not all on one line (relative tolerance 1e-9)."""
    if len(xy) < 3:
        return False
    sv = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    return bool(sv[1] > 1e-9 * max(sv[0], 1e-300))


def truss_model(lattice: Lattice, *, E: float = STEEL_E, area: float = TUBE_AREA, density: float = STEEL_DENSITY,
                g: float = GRAVITY, meters_per_unit: float = 0.001, lateral_load: float = 1.0,
                support_tolerance: float | None = None) -> dict:
    """The pinned-base truss that :func:`solve_truss` solves, in SI units: ``positions_m`` (N, 3), ``edges`` (E, 2),
    ``fixed`` (N, 3) bool, ``ea_n`` (E * A, N), ``E_pa``, ``area_m2``, ``lengths_m`` (E,), ``loads`` (case name ->
    (N, 3) N: ``self_weight``, ``lateral``), ``total_weight_n`` and ``lateral_total_n`` (see :func:`solve_truss`)."""
    n, e = lattice.n_nodes, lattice.n_edges
    supported = floor_supports(lattice, support_tolerance)
    length_m = lattice.lengths() * meters_per_unit
    weight = density * area * length_m * g  # (E,) N
    f_sw = np.zeros((n, 3))
    if e:
        np.add.at(f_sw[:, 2], lattice.edges[:, 0], -0.5 * weight)
        np.add.at(f_sw[:, 2], lattice.edges[:, 1], -0.5 * weight)
    total_weight = float(weight.sum())
    lateral_total = float(lateral_load) * total_weight
    f_lat = np.zeros((n, 3))
    if n:
        f_lat[:, 0] = lateral_total / n
    return {"positions_m": lattice.positions * meters_per_unit, "edges": lattice.edges.astype(np.int64),
            "fixed": np.repeat(supported[:, None], 3, axis=1), "ea_n": float(E) * float(area), "E_pa": float(E),
            "area_m2": float(area), "lengths_m": length_m, "loads": {"self_weight": f_sw, "lateral": f_lat},
            "total_weight_n": total_weight, "lateral_total_n": lateral_total}


def solve_truss(
    lattice: Lattice,
    *,
    E: float = STEEL_E,
    area: float = TUBE_AREA,
    density: float = STEEL_DENSITY,
    g: float = GRAVITY,
    meters_per_unit: float = 0.001,
    lateral_load: float = 1.0,
    support_tolerance: float | None = None,
    tolerance: float = 1e-10,
    dense_limit: int = DENSE_RANK_LIMIT,
) -> dict:
    """Self-weight and lateral load cases of ``lattice`` as a pinned-base steel truss.

    Args:
        lattice: nodes (scene units) and struts.
        E: Young's modulus, Pa (210 GPa steel).
        area: strut cross-section, m^2 (48.3 x 3.2 mm tube: 4.534e-4 m^2).
        density: kg/m^3, for the self-weight (7850, steel).
        g: gravitational acceleration, m/s^2.
        meters_per_unit: metres per scene unit (0.001: the 1000-cube is 1 m).
        lateral_load: total +X load as a multiple of the total self-weight, in equal shares
            on every node (1.0: the weight acting sideways).
        support_tolerance: scene units above the lowest node still pinned (default 1 % of
            the mean strut length).
        tolerance, dense_limit: mechanism detection (see :func:`zero_energy_modes`).

    Returns:
        A dict with the inputs, ``supports`` (pinned nodes), ``free_dofs``, ``mechanism``,
        ``zero_energy_modes``, ``total_weight_n``, ``lateral_total_n`` and sections
        ``self_weight`` and ``lateral``, each: ``max_displacement_m``, ``mean_displacement_m``
        (over all nodes), ``max_abs_stress_mpa``, ``mean_abs_stress_mpa``, ``compliance_j``
        (f . u), ``tension``, ``compression`` (strut counts, |force| above 1e-9 of the largest),
        ``max_tension_n``, ``max_compression_n``, ``residual`` and ``axial_forces`` ((E,)
        NumPy array, N, + tension; drop it before writing JSON). For a mechanism every
        value of a section is ``None`` except ``mechanism: true``.
    """
    model = truss_model(lattice, E=E, area=area, density=density, g=g, meters_per_unit=meters_per_unit,
                        lateral_load=lateral_load, support_tolerance=support_tolerance)
    supported, length_m = model["fixed"][:, 0], model["lengths_m"]
    f_sw, f_lat = model["loads"]["self_weight"], model["loads"]["lateral"]
    total_weight, lateral_total = model["total_weight_n"], model["lateral_total_n"]
    res = solve_pin_jointed(model["positions_m"], model["edges"], model["fixed"], model["loads"], ea=model["ea_n"],
                            tolerance=tolerance, dense_limit=dense_limit)
    out = {
        "E_pa": float(E),
        "area_m2": float(area),
        "density_kg_m3": float(density),
        "g": float(g),
        "meters_per_unit": float(meters_per_unit),
        "lateral_load_ratio": float(lateral_load),
        "supports": int(supported.sum()),
        "zero_length_struts": int(np.count_nonzero(length_m <= 0)),
        "free_dofs": res["free_dofs"],
        "mechanism": res["mechanism"],
        "zero_energy_modes": res["zero_energy_modes"],
        "total_weight_n": total_weight,
        "lateral_total_n": lateral_total,
    }
    for name, f in (("self_weight", f_sw), ("lateral", f_lat)):
        out[name] = _case_summary(res[name], f, area, res["mechanism"])
    return out


def _case_summary(case: dict, f: np.ndarray, area: float, mechanism: bool) -> dict:
    keys = ("max_displacement_m", "mean_displacement_m", "max_abs_stress_mpa", "mean_abs_stress_mpa",
            "compliance_j", "tension", "compression", "max_tension_n", "max_compression_n", "residual",
            "axial_forces")
    if mechanism:
        return {"mechanism": True, **dict.fromkeys(keys)}
    disp, axial = case["displacements"], case["axial_forces"]
    dn = np.linalg.norm(disp, axis=1)
    stress = np.abs(axial) / area / 1e6
    tol = 1e-9 * float(np.abs(axial).max()) if len(axial) else 0.0
    return {
        "mechanism": False,
        "max_displacement_m": float(dn.max()) if len(dn) else 0.0,
        "mean_displacement_m": float(dn.mean()) if len(dn) else 0.0,
        "max_abs_stress_mpa": float(stress.max()) if len(stress) else 0.0,
        "mean_abs_stress_mpa": float(stress.mean()) if len(stress) else 0.0,
        "compliance_j": float(np.sum(f * disp)),
        "tension": int(np.count_nonzero(axial > tol)),
        "compression": int(np.count_nonzero(axial < -tol)),
        "max_tension_n": float(max(axial.max(), 0.0)) if len(axial) else 0.0,
        "max_compression_n": float(max(-axial.min(), 0.0)) if len(axial) else 0.0,
        "residual": case["residual"],
        "axial_forces": axial,
    }
