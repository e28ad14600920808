"""TRON's linear algebra: Steihaug-Toint truncated CG with its preconditioners, and the
sparse positive-definite test-and-solve of the direct face step (inner_tron.py).

Steihaug CG runs in the full space with a 0/1 mask for the free variables (products
``mask * (B @ (mask * d))``), so a sparse matrix is never sliced. Preconditioners: ``diag``
(|diag B|, floored) and ``ichol`` (Cholesky of ``B_FF + tau I`` with Lin & Moré's shift
strategy: LAPACK for dense models, scipy's incomplete LU for sparse ones); with a
preconditioner M the trust region is ``||w||_M <= Delta``, tracked by the recurrences of Conn,
Gould & Toint, *Trust-Region Methods* (2000), section 7.5.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dpotrf, dpotrs

CG_CONVERGED, CG_BOUNDARY, CG_NEGCURV, CG_MAXIT = 1, 2, 3, 4


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


class Precond:
    """z = M^-1 r restricted to the free variables (zeros elsewhere)."""

    def __init__(self, kind: str, B: np.ndarray | sp.csr_matrix, free: np.ndarray):
        self.kind = kind
        self.free = free
        if kind == "none":
            return
        if kind == "diag":
            d = np.abs(B.diagonal())
            scale = float(np.max(d[free], initial=0.0))
            self.inv = np.where(free, 1.0 / np.maximum(d, max(1e-12 * scale, 1e-300)), 0.0)
            return
        idx = np.flatnonzero(free)
        self.idx = idx
        if isinstance(B, np.ndarray):
            Bf = B[np.ix_(idx, idx)]
        else:
            Bf = B[idx][:, idx].tocsc()
        dmin = float(np.min(Bf.diagonal())) if idx.size else 1.0
        fro = max(float(np.sqrt((Bf.multiply(Bf)).sum()) if sp.issparse(Bf)
                        else np.linalg.norm(Bf)), 1e-12)
        # Lin & Moré (1999, section 4): start with no shift when the diagonal is positive,
        # else -min diag + 1e-3 ||B||_F, and double the shift until the factorization exists.
        tau = 0.0 if dmin > 0 else -dmin + 1e-3 * fro
        self.fact = None
        for _ in range(60):
            try:
                if isinstance(Bf, np.ndarray):
                    L, info = dpotrf(Bf + tau * np.eye(idx.size), lower=1, clean=0)
                    if info != 0:
                        raise np.linalg.LinAlgError("not positive definite")
                    self.fact = L
                    self.dense = True
                else:
                    ilu = spla.spilu(Bf + tau * sp.identity(idx.size, format="csc"),
                                     drop_tol=1e-4, fill_factor=10)
                    if not np.all(np.isfinite(ilu.U.diagonal())) or \
                            np.any(ilu.U.diagonal() <= 0):
                        raise np.linalg.LinAlgError("ilu not positive")
                    self.fact = ilu
                    self.dense = False
                break
            except (np.linalg.LinAlgError, RuntimeError):
                tau = max(2 * tau, 1e-3 * fro)
        if self.fact is None:
            self.kind = "none"

    def __call__(self, r: np.ndarray) -> np.ndarray:
        if self.kind == "none":
            return r
        if self.kind == "diag":
            return r * self.inv
        z = np.zeros_like(r)
        if self.dense:
            z[self.idx] = dpotrs(self.fact, r[self.idx], lower=1)[0]
        else:
            z[self.idx] = self.fact.solve(r[self.idx])
        return z


def steihaug(B: np.ndarray | sp.csr_matrix, fm: np.ndarray, gf: np.ndarray, delta: float,
             tol: float, maxit: int, pre: Precond) -> tuple[np.ndarray, int, int]:
    """Steihaug-Toint truncated (preconditioned) CG for min gf'w + 1/2 w'Bw, ||w||_M <= delta,
    on the free variables (mask fm, gf already masked). Returns (w, info, iterations)."""
    w = np.zeros(gf.size)
    r = -gf
    rr = float(r @ r)
    tol2 = tol * tol
    if rr <= tol2:
        return w, CG_CONVERGED, 0
    plain = pre.kind == "none"
    z = r if plain else pre(r) * fm
    d = z.copy()
    rz = rr if plain else float(r @ z)
    wMw = wMd = 0.0
    dMd = rz
    delta2 = delta * delta
    for k in range(maxit):
        Bd = (B @ d) * fm
        dBd = float(d @ Bd)
        if dBd <= 0.0 or rz <= 0.0:
            return w + to_boundary(wMw, wMd, dMd, delta2) * d, CG_NEGCURV, k + 1
        alpha = rz / dBd
        wMw_new = wMw + alpha * (2.0 * wMd + alpha * dMd)
        if wMw_new >= delta2:
            return w + to_boundary(wMw, wMd, dMd, delta2) * d, CG_BOUNDARY, k + 1
        w += alpha * d
        r -= alpha * Bd
        rr = float(r @ r)
        if rr <= tol2:
            return w, CG_CONVERGED, k + 1
        if plain:
            z, rz_new = r, rr
        else:
            z = pre(r) * fm
            rz_new = float(r @ z)
        beta = rz_new / rz
        wMd = beta * (wMd + alpha * dMd)
        dMd = rz_new + beta * beta * dMd
        wMw = wMw_new
        d = z + beta * d
        rz = rz_new
    return w, CG_MAXIT, maxit


def to_boundary(wMw: float, wMd: float, dMd: float, delta2: float) -> float:
    """Positive root tau of ||w + tau d||_M = delta."""
    if dMd <= 0.0:
        return 0.0
    disc = wMd * wMd + dMd * max(delta2 - wMw, 0.0)
    return (-wMd + math.sqrt(disc)) / dMd


def sparse_spd_solve(B: sp.csr_matrix, idx: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """B_FF^-1 b when B_FF (rows/columns idx of B) is positive definite, else None.

    scipy has no sparse Cholesky: SuperLU in symmetric mode with diagonal pivoting gives the
    inertia through the signs of U's diagonal (Sylvester), as in inner_active.py's
    ``_SparseLDL``. Positive definite iff every pivot is positive and none was off-diagonal.
    """
    Bf = B[idx][:, idx].tocsc()
    try:
        lu = spla.splu(Bf, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:  # exactly singular
        return None
    d = lu.U.diagonal()
    if not (np.all(d > 0) and np.all(np.isfinite(d)) and np.array_equal(lu.perm_r, lu.perm_c)):
        return None
    w = lu.solve(b)
    return w if np.all(np.isfinite(w)) else None
