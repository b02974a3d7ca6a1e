"""Infinitesimal rigidity: the rank of the rigidity matrix against 3N - 6.

The rigidity matrix R (E x 3N) has one row per strut (i, j): the unit vector u from node j to
node i in the three columns of node i and -u in those of node j. A velocity field v (3N,) is an
infinitesimal motion when R v = 0 (no strut changes length to first order). The rigid-body
motions always are (6 of them, 5 when all nodes are collinear, 3 for one node), so
``rank(R) <= 3N - trivial`` and the framework is infinitesimally rigid when equality holds; the
internal mechanisms are ``3N - trivial - rank`` and the states of self-stress ``E - rank``.

Rank, four methods (``method="auto"`` picks by size: the SVD, the Gram matrix, then LOBPCG):

* ``"svd"`` (N <= ``svd_max_nodes``, default 300): all singular values of the dense R (LAPACK
  gesdd); one counts when above ``rtol * sigma_max`` (default ``rtol`` 1e-10; float64 rounding
  puts the zero ones near 1e-15 sigma_max).
* ``"gram"`` (N <= ``dense_max_nodes``, default 1500): all eigenvalues of the dense Gram matrix
  of the smaller side (R^T R or R R^T, LAPACK syevr), several times faster than the SVD. Its
  zero eigenvalues come out near 1e-15 lambda_max (squaring halves the digits), so one counts
  when above ``gram_rtol * lambda_max`` (default 1e-10, singular values above 1e-5 sigma_max).
* ``"lobpcg"`` (larger): the mechanisms found by SciPy's iterative block eigensolver on K = R^T R, matrix-free,
  preconditioned, the rigid-body motions removed as constraints (:mod:`.mechanisms`, where its tolerance is
  stated: eigenvalues below 1e-8 lambda_max are zero). Its cost grows about linearly: 100,000 perturbed FCC nodes
  in about a minute on two CPU cores (``bench/rigidity_scaling.py``).
* ``"sparse"`` (on request): the nullity of R is the number of zero eigenvalues of the sparse PSD
  matrix K = R^T R. ARPACK's Lanczos (``scipy.sparse.linalg.eigsh``) in shift-invert mode about
  ``-1e-8 lambda_max`` (K + shift is positive definite, so its sparse LU exists) returns the k
  smallest eigenvalues; those below ``gram_rtol * lambda_max`` are zero. k starts at 32 more than
  a lower bound of the nullity (trivial motions, 3N - E) and doubles while all k are zero, up to
  ``max_sparse_k`` (default 4096); past it the mechanisms are a lower bound (``exact: false``).
  The 3N x 3N shifted matrix is factorised once (SuperLU, minimum-degree ordering on K + K^T);
  its fill-in dominates: about 4 s for 5,000 FCC nodes and 12 s (45 M factor entries) for 10,000
  on two CPU cores, growing faster than linearly. Lattices with hundreds of mechanisms are
  slower (k grows).

All report the gap: the largest singular value counted as zero and the smallest counted as
non-zero, relative to sigma_max, so a near-mechanism is visible.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh, splu

from warp_lattice.lattice import Lattice

SVD_MAX_NODES = 300
DENSE_MAX_NODES = 1500
RTOL = 1e-10
GRAM_RTOL = 1e-10
MAX_SPARSE_K = 4096
ZERO_TOL = 1e-8
"""The LOBPCG method's threshold on eigenvalues of R^T R / lambda_max (``mechanisms.ZERO_TOL``)."""


def rigidity_matrix(lattice: Lattice) -> sp.csr_matrix:
    """(E, 3N) sparse CSR float64: row e holds u_e at node i's columns and -u_e at node j's.

    u_e is the unit vector from node j to node i of strut e = (i, j); a zero-length strut gives
    a zero row.
    """
    n, e = lattice.n_nodes, lattice.n_edges
    if e == 0:
        return sp.csr_matrix((0, 3 * n))
    i, j = lattice.edges[:, 0].astype(np.int64), lattice.edges[:, 1].astype(np.int64)
    d = lattice.positions[i] - lattice.positions[j]
    length = np.linalg.norm(d, axis=1, keepdims=True)
    u = np.divide(d, length, out=np.zeros_like(d), where=length > 0)
    rows = np.repeat(np.arange(e), 6)
    cols = np.concatenate([3 * i[:, None] + np.arange(3), 3 * j[:, None] + np.arange(3)], axis=1).ravel()
    vals = np.concatenate([u, -u], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(e, 3 * n))


def trivial_motions(positions: np.ndarray, rtol: float = 1e-9) -> int:
    """Rigid-body motions of a point set: 0 (none), 3 (one point), 5 (collinear) or 6."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return 0
    s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    scale = max(float(np.abs(p).max()), 1e-300)
    dim = int(np.count_nonzero(s > rtol * scale * np.sqrt(len(p))))
    return {0: 3, 1: 5}.get(dim, 6)


def _counted(values: np.ndarray, vmax: float, rtol: float, sqrt: bool):
    """Rank, and the smallest non-zero / largest zero singular value relative to sigma_max."""
    rel = np.clip(values, 0.0, None) / vmax
    nonzero = rel > rtol
    if sqrt:
        rel = np.sqrt(rel)
    return (int(nonzero.sum()), float(rel[nonzero].min()) if nonzero.any() else None,
            float(rel[~nonzero].max()) if (~nonzero).any() else None)


def _svd(r: sp.csr_matrix, rtol: float):
    s = scipy.linalg.svdvals(r.toarray(), check_finite=False)
    smax = float(s.max())
    return (*_counted(s, smax, rtol, sqrt=False), smax) if smax > 0 else (0, None, None, 0.0)


def _gram(r: sp.csr_matrix, rtol: float):
    g = (r.T @ r) if r.shape[0] >= r.shape[1] else (r @ r.T)
    lam = scipy.linalg.eigvalsh(g.toarray(), check_finite=False, driver="evr")
    lmax = float(lam.max())
    return (*_counted(lam, lmax, rtol, sqrt=True), float(np.sqrt(lmax))) if lmax > 0 else (0, None, None, 0.0)


def _sparse(r: sp.csr_matrix, nullity_floor: int, rtol: float, max_k: int):
    ncols = r.shape[1]
    k_mat = (r.T @ r).tocsc()
    lam_max = float(eigsh(k_mat, k=1, which="LA", return_eigenvectors=False, tol=1e-6)[0])
    if lam_max <= 0:
        return 0, None, None, 0.0, True
    shift = -1e-8 * lam_max
    lu = splu((k_mat - shift * sp.identity(ncols, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
              options={"SymmetricMode": True})  # factorised once, reused as k grows
    op_inv = LinearOperator(k_mat.shape, matvec=lu.solve, dtype=np.float64)
    k = min(nullity_floor + 32, ncols - 1)
    while True:
        lam = eigsh(k_mat, k=k, sigma=shift, which="LM", OPinv=op_inv, return_eigenvectors=False)
        nullity = int(np.count_nonzero(lam <= rtol * lam_max))
        if nullity < k or k >= min(max_k, ncols - 1):
            break
        k = min(2 * k, max_k, ncols - 1)
    exact = nullity < k or k >= ncols - 1
    _, small_nz, large_z = _counted(lam, lam_max, rtol, sqrt=True)
    return ncols - nullity, small_nz, large_z, float(np.sqrt(lam_max)), exact


def rigidity_analysis(
    lattice: Lattice,
    *,
    method: str = "auto",
    rtol: float = RTOL,
    gram_rtol: float = GRAM_RTOL,
    svd_max_nodes: int = SVD_MAX_NODES,
    dense_max_nodes: int = DENSE_MAX_NODES,
    max_sparse_k: int = MAX_SPARSE_K,
) -> dict:
    """Rank of the rigidity matrix, mechanisms and self-stresses, JSON-ready.

    Args:
        method: ``"auto"``, ``"svd"``, ``"gram"``, ``"lobpcg"`` or ``"sparse"`` (module docstring).
        rtol: the SVD's relative singular-value threshold.
        gram_rtol: the Gram and sparse methods' relative eigenvalue threshold (on R^T R).
        svd_max_nodes, dense_max_nodes: ``"auto"`` uses the SVD up to the first, the dense Gram
            matrix up to the second and LOBPCG beyond.
        max_sparse_k: most eigenvalues the sparse method asks for.

    Returns:
        ``method`` ("svd", "gram", "lobpcg" or "sparse"), ``tolerance`` (its threshold), ``rows`` (E),
        ``columns`` (3N), ``rank``, ``laman`` (3N - 6), ``dof`` (3N - 6 - rank, unclamped; for
        N >= 3 non-collinear nodes the internal mechanisms), ``trivial`` (6, 5, 3 or 0 rigid-body
        motions), ``mechanisms`` (3N - trivial - rank, clamped at 0), ``self_stresses``
        (E - rank), ``rigid`` (no mechanism), ``exact`` (False when the sparse method stopped at
        ``max_sparse_k``, or LOBPCG before it settled), ``sigma_max``,
        ``smallest_nonzero_rel`` and ``largest_zero_rel`` (singular values / sigma_max; None
        when there is none).
    """
    n, e = lattice.n_nodes, lattice.n_edges
    r = rigidity_matrix(lattice)
    trivial = trivial_motions(lattice.positions)
    if method == "auto":
        method = "svd" if n <= svd_max_nodes else "gram" if n <= dense_max_nodes else "lobpcg"
    if method not in ("svd", "gram", "sparse", "lobpcg"):
        raise ValueError(f"unknown rigidity method {method!r} (auto, svd, gram, sparse or lobpcg)")
    exact = True
    if e == 0 or n < 2:
        rank, small_nz, large_z, smax = 0, None, None, 0.0
    elif method == "svd":
        rank, small_nz, large_z, smax = _svd(r, rtol)
    elif method == "gram":
        rank, small_nz, large_z, smax = _gram(r, gram_rtol)
    elif method == "lobpcg":
        from warp_lattice.analysis.mechanisms import find_mechanisms

        m = find_mechanisms(lattice, method="lobpcg")
        rank, exact, smax = m.rank(n), m.exact, float(np.sqrt(m.lambda_max))
        small_nz = float(np.sqrt(m.next_value)) if m.next_value is not None else None
        large_z = float(np.sqrt(m.values.max())) if m.count else None
    else:
        floor = max(trivial, 3 * n - e)
        rank, small_nz, large_z, smax, exact = _sparse(r, floor, gram_rtol, max_sparse_k)
    mechanisms = 3 * n - trivial - rank
    return {
        "method": method,
        "tolerance": rtol if method == "svd" else ZERO_TOL if method == "lobpcg" else gram_rtol,
        "rows": e,
        "columns": 3 * n,
        "rank": int(rank),
        "laman": 3 * n - 6,
        "dof": 3 * n - 6 - int(rank),
        "trivial": trivial,
        "mechanisms": max(int(mechanisms), 0),
        "self_stresses": e - int(rank),
        "rigid": bool(mechanisms <= 0 and exact),
        "exact": bool(exact),
        "sigma_max": smax,
        "smallest_nonzero_rel": small_nz,
        "largest_zero_rel": large_z,
    }
