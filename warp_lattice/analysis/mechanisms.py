"""The mechanisms of a lattice: an orthonormal basis of its internal infinitesimal motions, at any size.

A motion v (3N,) is infinitesimal when R v = 0 (R the rigidity matrix, :func:`~.rigidity.rigidity_matrix`); the
rigid-body motions always are, and are removed exactly: the basis returned spans the null space of R orthogonal to
them (:func:`rigid_motions`, 6 of them, 5 for collinear nodes, 3 for one node). Its dimension is the number of
mechanisms, ``3N - trivial - rank(R)``.

Two methods (``method="auto"`` picks by size):

* ``"dense"`` (N <= ``DENSE_MAX_NODES``): every eigenpair of the dense K = R^T R (LAPACK syevr); exact up to
  rounding (about 1e-15 lambda_max, far below the threshold).
* ``"lobpcg"`` (larger): the smallest eigenpairs of K = R^T R by SciPy's block eigensolver
  (``scipy.sparse.linalg.lobpcg``), matrix-free (K v = R^T (R v)), constrained to the complement of the rigid-body
  motions, preconditioned by an additive multilevel method (:func:`multilevel_preconditioner`): the 3 x 3 block
  diagonal of K plus, at each level, the rigid-body motions of spatial aggregates (about ``AGGREGATE_NODES`` nodes,
  then ``LEVEL_RATIO`` times as many at each coarser level), with a block Jacobi of each level's Galerkin matrix
  and an exact solve at the coarsest (at most ``COARSE_DIRECT`` columns); its cost grows linearly with N. The
  block starts at ``INITIAL_BLOCK`` vectors (more where 3N - E says there are more mechanisms) and doubles while
  every one of them is a mechanism; where it would pass a fifth of 3N (a tenth when it grows), the dense method
  answers instead (SciPy's LOBPCG would then solve densely, without the constraints).

The tolerance, one for both: a unit motion v is a mechanism when ``|R v|^2 <= ZERO_TOL * lambda_max`` (lambda_max
the largest eigenvalue of K; singular values below 1e-4 sigma_max). The iterative method stops when each Ritz pair
up to the first non-zero one is either a mechanism whose residual |K v - theta v| is at most
``RESIDUAL_TOL * lambda_max`` or whose Ritz value is at most ``QUOTIENT_TOL * lambda_max`` (the k-th Ritz value bounds
the k-th eigenvalue from above, so the count is certain, and the residual is then at most sqrt(theta lambda_max),
3e-5 lambda_max: on a million nodes the residuals fall far more slowly than the Ritz values), or lies above the
threshold by more than its residual (an eigenvalue lies within the residual of every Ritz value); ``exact`` is False
when it stopped at ``MAX_ITERATIONS`` or ``MAX_BLOCK`` instead.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh, lobpcg, splu

from warp_lattice.analysis.rigidity import rigidity_matrix, trivial_motions
from warp_lattice.lattice import Lattice

DENSE_MAX_NODES = 400
ZERO_TOL = 1e-8
RESIDUAL_TOL = 1e-6
QUOTIENT_TOL = 1e-9
INITIAL_BLOCK = 8
MAX_BLOCK = 512
MAX_ITERATIONS = 600
CHUNK = 15
AGGREGATE_NODES = 40
LEVEL_RATIO = 8
COARSE_DIRECT = 6000


@dataclass(frozen=True)
class Mechanisms:
    """The internal infinitesimal motions of a lattice."""

    basis: np.ndarray
    """(3N, m) float64, orthonormal columns, orthogonal to the rigid-body motions."""
    values: np.ndarray
    """(m,) |R v|^2 / lambda_max of each column (at most ``tolerance``)."""
    trivial: int
    """Rigid-body motions removed (6, 5, 3 or 0)."""
    method: str
    tolerance: float
    lambda_max: float
    next_value: float | None
    """The smallest eigenvalue of K above the threshold, / lambda_max (None when not computed)."""
    exact: bool
    iterations: int
    seconds: float

    @property
    def count(self) -> int:
        return int(self.basis.shape[1])

    def rank(self, n_nodes: int) -> int:
        """The rank of the rigidity matrix: 3N - trivial - mechanisms."""
        return 3 * n_nodes - self.trivial - self.count

    def summary(self, n_nodes: int) -> dict:
        """JSON-ready numbers (no basis)."""
        return {"method": self.method, "tolerance": self.tolerance, "rank": self.rank(n_nodes),
                "needed": 3 * n_nodes - self.trivial, "mechanisms": self.count, "trivial": self.trivial,
                "exact": self.exact, "lambda_max": self.lambda_max, "next_value": self.next_value,
                "iterations": self.iterations, "seconds": self.seconds}


def rigid_motions(positions: np.ndarray) -> np.ndarray:
    """(3N, t) orthonormal basis of the rigid-body motions of a point set (t = :func:`~.rigidity.trivial_motions`)."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    t = trivial_motions(p)
    if t == 0:
        return np.zeros((3 * n, 0))
    q = p - p.mean(axis=0)
    scale = max(float(np.abs(q).max()), 1e-300)
    cols = np.zeros((3 * n, 6))
    for a in range(3):
        axis = np.eye(3)[a]
        cols[a::3, a] = 1.0
        cols[:, 3 + a] = np.cross(axis, q / scale).ravel()
    u, s, _ = np.linalg.svd(cols, full_matrices=False)
    return u[:, :t] if s[t - 1] > 1e-9 * s[0] else u[:, : int(np.count_nonzero(s > 1e-9 * s[0]))]


def find_mechanisms(lattice: Lattice, *, method: str = "auto", dense_max_nodes: int = DENSE_MAX_NODES,
                    zero_tol: float = ZERO_TOL, residual_tol: float = RESIDUAL_TOL,
                    max_iterations: int = MAX_ITERATIONS, max_block: int = MAX_BLOCK, seed: int = 0) -> Mechanisms:
    """The mechanisms of ``lattice`` (module docstring): ``"auto"``, ``"dense"`` or ``"lobpcg"``."""
    n = lattice.n_nodes
    if method == "auto":
        method = "dense" if n <= dense_max_nodes else "lobpcg"
    if method not in ("dense", "lobpcg"):
        raise ValueError(f"unknown mechanism method {method!r} (auto, dense or lobpcg)")
    t0 = time.perf_counter()
    r = rigidity_matrix(lattice)
    rigid = rigid_motions(lattice.positions)
    found = None
    if method == "lobpcg" and lattice.n_edges:
        found = _iterative(lattice, r, rigid, zero_tol, residual_tol, max_iterations, max_block, seed)
    if found is None:  # asked for, or a block too large for the iterative solver (over a fifth of 3N)
        basis, values, lmax, nxt = _dense(r, rigid, zero_tol)
        return Mechanisms(basis, values, rigid.shape[1], "dense", zero_tol, lmax, nxt, True, 0,
                          time.perf_counter() - t0)
    basis, values, lmax, nxt, exact, its = found
    return Mechanisms(basis, values, rigid.shape[1], "lobpcg", zero_tol, lmax, nxt, exact, its,
                      time.perf_counter() - t0)


def _dense(r: sp.csr_matrix, rigid: np.ndarray, zero_tol: float):
    cols = r.shape[1]
    if r.shape[0] == 0:
        return _complement(np.eye(cols), rigid), np.zeros(cols - rigid.shape[1]), 0.0, None
    lam, vec = scipy.linalg.eigh((r.T @ r).toarray(), check_finite=False, driver="evd")
    lmax = float(lam[-1])
    lam = lam / lmax
    zero = lam <= zero_tol
    basis = _complement(vec[:, zero], rigid)
    values = np.clip(np.einsum("ij,ij->j", basis, (r.T @ (r @ basis))) / lmax, 0.0, None)
    above = lam[~zero]
    return basis, values, lmax, float(above.min()) if len(above) else None


def _complement(z: np.ndarray, rigid: np.ndarray) -> np.ndarray:
    """Orthonormal basis of span(z) orthogonal to the rigid motions (which lie in it)."""
    if z.shape[1] == 0:
        return z
    w = z - rigid @ (rigid.T @ z)
    u, s, _ = np.linalg.svd(w, full_matrices=False)
    return u[:, s > 0.5]


def _iterative(lattice: Lattice, r: sp.csr_matrix, rigid: np.ndarray, zero_tol: float, residual_tol: float,
               max_iterations: int, max_block: int, seed: int):
    ncols = r.shape[1]
    free = ncols - rigid.shape[1]
    block = min(max(INITIAL_BLOCK, 3 * lattice.n_nodes - lattice.n_edges - rigid.shape[1] + INITIAL_BLOCK), free)
    if 5 * block >= ncols:  # SciPy's LOBPCG would switch to a dense solve without constraints
        return None
    rt = r.T.tocsr()
    op = LinearOperator((ncols, ncols), matvec=lambda x: rt @ (r @ x), matmat=lambda x: rt @ (r @ x),
                        dtype=np.float64)
    rng = np.random.default_rng(seed)
    lmax = float(eigsh(op, k=1, which="LA", tol=1e-3, ncv=20, return_eigenvectors=False,
                       v0=rng.standard_normal(ncols))[0])
    precond = multilevel_preconditioner(lattice, r, lmax)
    x = rng.standard_normal((ncols, block))
    its, exact = 0, False
    while True:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "not reaching the requested tolerance": the chunk's own check decides
            lam, v = lobpcg(op, x, M=precond, Y=rigid, tol=residual_tol * lmax, maxiter=CHUNK, largest=False)
        its += CHUNK
        order = np.argsort(lam)
        lam, v = lam[order], v[:, order]
        res = np.linalg.norm(op.matmat(v) - v * lam, axis=0)
        zero = lam <= zero_tol * lmax
        if zero.all() and block < min(max_block, free):  # the null space may be larger than the block
            if 10 * block >= ncols:
                return None
            grow = min(2 * block, max_block, free) - block
            x, block = np.hstack([v, rng.standard_normal((ncols, grow))]), block + grow
            continue
        first = int(np.argmin(zero)) if not zero.all() else len(lam)
        # a mechanism pair is settled by its residual, or by a Rayleigh quotient so far below the threshold that
        # the count is certain (min-max) and the residual bounded anyway: |K v - theta v|^2 <= lambda_max theta
        settled = bool(np.all((res[:first] <= residual_tol * lmax) | (lam[:first] <= QUOTIENT_TOL * lmax))) and (
            first == len(lam) or lam[first] - res[first] > zero_tol * lmax)
        if settled or its >= max_iterations:
            exact = settled and first < len(lam)
            break
        x = v
    basis = v[:, zero]
    basis, _ = np.linalg.qr(basis - rigid @ (rigid.T @ basis)) if basis.shape[1] else (basis, None)
    nxt = float(lam[~zero].min() / lmax) if (~zero).any() else None
    return basis, np.clip(lam[zero] / lmax, 0.0, None), lmax, nxt, exact, its


def multilevel_preconditioner(lattice: Lattice, r: sp.csr_matrix, lmax: float,
                              aggregate_nodes: int = AGGREGATE_NODES, level_ratio: int = LEVEL_RATIO,
                              coarse_direct: int = COARSE_DIRECT) -> LinearOperator:
    """An SPD approximate inverse of K = R^T R: additive over the scales, 3 x 3 block Jacobi on the nodes plus, at
    each level, the rigid-body motions of spatial aggregates.

    Level 1 aggregates the nodes of grid cells of about ``aggregate_nodes`` nodes, each later level cells of
    ``level_ratio`` times as many. Each level contributes P_l S_l P_l^T, where P_l's columns are the orthonormalised
    rigid-body motions of each aggregate's nodes (up to 6 a cell) and S_l approximates (P_l^T K P_l)^-1: its 6 x 6
    block Jacobi, shifted by 1e-3 lambda_max, while the level has more than ``coarse_direct`` columns, and its
    exact inverse (factorised once by SuperLU, shifted by 1e-6 lambda_max) at the last, coarsest level. Every term is
    positive definite, so their sum is, also on the mechanisms where K is singular. The cost of an application and
    of the set-up grows linearly with N (a single factorised coarse level, as before, grew much faster: its
    factorisation alone took most of the time at 1e5 nodes and did not finish at 1e6).
    """
    p, e = lattice.positions, lattice.edges.astype(np.int64)
    n = len(p)
    d = p[e[:, 0]] - p[e[:, 1]]
    u = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    uu = u[:, :, None] * u[:, None, :]
    diag = np.zeros((n, 3, 3))
    np.add.at(diag, e[:, 0], uu)
    np.add.at(diag, e[:, 1], uu)
    inv = np.linalg.inv(diag + 1e-3 * lmax * np.eye(3))
    jacobi = sp.bsr_matrix((inv, np.arange(n), np.arange(n + 1)), shape=(3 * n, 3 * n)).tocsr()
    levels = []
    size = float(aggregate_nodes)
    while True:
        prolong, starts = _aggregate_motions(p, size)
        rp = (r @ prolong).tocsc()
        coarse = (rp.T @ rp).tocsr()
        cols = prolong.shape[1]
        last = cols <= coarse_direct or len(starts) <= 2
        if last:
            solve = splu((coarse + 1e-6 * lmax * sp.identity(cols)).tocsc()).solve
        else:
            solve = _block_jacobi(coarse, starts, 1e-3 * lmax).__matmul__
        levels.append((prolong.tocsr(), prolong.T.tocsr(), solve))
        if last:
            break
        size *= level_ratio

    def apply(x):
        x = np.asarray(x)
        xx = x.reshape(-1, 1) if x.ndim == 1 else x
        out = jacobi @ xx
        for prolong, restrict, solve in levels:
            out += prolong @ np.asarray(solve(np.asarray(restrict @ xx)))
        return out.ravel() if x.ndim == 1 else out

    op = LinearOperator((3 * n, 3 * n), matvec=apply, matmat=apply, dtype=np.float64)
    op.levels = len(levels)
    return op


def _block_jacobi(coarse: sp.csr_matrix, starts: np.ndarray, shift: float) -> sp.csr_matrix:
    """The inverse of ``coarse``'s diagonal blocks (columns ``starts[k]:starts[k+1]``, at most 6), each shifted."""
    cols = coarse.shape[0]
    block = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
    local = np.arange(cols) - starts[block]
    c = coarse.tocoo()
    keep = block[c.row] == block[c.col]
    dense = np.zeros((len(starts) - 1, 6, 6))
    dense[block[c.row[keep]], local[c.row[keep]], local[c.col[keep]]] = c.data[keep]
    width = np.diff(starts)
    pad = np.arange(6)[None, :] >= width[:, None]  # unused slots of blocks under 6 columns: identity
    dense += shift * np.eye(6) + pad[:, :, None] * np.eye(6)[None]
    inverse = np.linalg.inv(dense)
    rows = np.repeat(np.arange(cols), width[block])
    cols_ = starts[block][:, None] + np.arange(6)[None, :]
    mask = np.arange(6)[None, :] < width[block][:, None]
    values = inverse[block, local][mask]
    return sp.csr_matrix((values, (rows, cols_[mask])), shape=(cols, cols))


def _aggregate_motions(p: np.ndarray, aggregate_nodes: float) -> tuple[sp.csr_matrix, np.ndarray]:
    """(3N, C) sparse, per grid cell an orthonormal basis of the rigid-body motions of its nodes; and (cells + 1,)
    the first column of each cell (its columns are contiguous)."""
    n = len(p)
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = np.maximum(hi - lo, 1e-12 * max(float(np.abs(p).max()), 1.0))
    cells = max(1, int(round((n / aggregate_nodes / np.prod(extent / extent.max())) ** (1 / 3))))
    h = extent.max() / cells
    ijk = np.minimum(np.floor((p - lo) / h).astype(np.int64), np.ceil(extent / h).astype(np.int64) - 1)
    ijk = np.maximum(ijk, 0)
    _, agg = np.unique(ijk[:, 0] * (1 << 42) + ijk[:, 1] * (1 << 21) + ijk[:, 2], return_inverse=True)
    order = np.argsort(agg, kind="stable")
    bounds = np.flatnonzero(np.diff(agg[order])) + 1
    rows, cols, vals, starts, col = [], [], [], [0], 0
    for idx in np.split(order, bounds):
        q = (p[idx] - p[idx].mean(axis=0)) / h
        b = np.zeros((3 * len(idx), 6))
        for a in range(3):
            b[a::3, a] = 1.0
            b[:, 3 + a] = np.cross(np.eye(3)[a], q).ravel()
        w, s, _ = np.linalg.svd(b, full_matrices=False)
        w = w[:, s > 1e-8 * s[0]]
        dof = (3 * idx[:, None] + np.arange(3)).ravel()
        rows.append(np.repeat(dof, w.shape[1]))
        cols.append(np.tile(np.arange(col, col + w.shape[1]), len(dof)))
        vals.append(w.ravel())
        col += w.shape[1]
        starts.append(col)
    matrix = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, col))
    return matrix, np.asarray(starts)
