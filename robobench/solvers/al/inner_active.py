"""The study's dedicated inner solver: an active-set trust-region Newton method.

At x, with g = grad phi and B its generalized Hessian (model.py):

1. *Active set* (Bertsekas' epsilon-active set, "Projected Newton methods for optimization
   problems with simple constraints", SIAM J. Control Optim. 20, 1982): a variable is *binding*
   when it lies within ``eps = min(EPS0, ||x - P(x - g)||_inf)`` of a bound and the gradient
   pushes it out of the box. Binding variables move by ``-g`` (clipped onto their bound by the
   projection below); the others are *free*.
2. *Newton step on the free variables* in a trust region, solved (nearly) exactly:
   ``min g_F'd + 1/2 d'B_FF d, ||d|| <= Delta`` by Moré & Sorensen's method ("Computing a
   trust region step", SIAM J. Sci. Stat. Comput. 4, 1983): a Cholesky factorization when
   ``B_FF`` is positive definite and the Newton step fits; otherwise the secular equation
   ``||d(sigma)|| = Delta`` on ``(B_FF + sigma I) d = -g_F``, via an eigendecomposition for up to
   :data:`DENSE_TRS_MAX` free variables of a dense model (exact, hard case included), else by
   safeguarded Newton with factorizations only: LAPACK Cholesky (dense) or SuperLU in
   symmetric mode whose pivots give the inertia (sparse).
3. *Projected search that bends around the box*: the trial point is ``P(x + d)``; it is
   accepted when the decrease of phi (after the magic step) is at least ``ETA`` of the model's
   along the bent step, and the radius is updated from that ratio. Otherwise a projected
   backtracking line search along ``P(x + a d)``, ``a = 1/2, 1/4, ...``, with an Armijo test on
   the projected step, accepts the first sufficient decrease and shrinks the radius to the
   accepted length (a trust-region / line-search hybrid, Nocedal & Yuan 1998).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dpotrf, dpotrs

from robobench.solvers.al.inner import (
    InnerSolver,
    InnerStats,
    IterCallback,
    trust_region_stop,
)
from robobench.solvers.al.model import ALModel

#: dense free sets up to this size use the eigendecomposition trust-region solver (exact, hard
#: case included); larger ones, and sparse models, Moré-Sorensen with factorizations only
DENSE_TRS_MAX = 200


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def trs_dense(H: np.ndarray, g: np.ndarray, delta: float, rtol: float = 1e-10
              ) -> tuple[np.ndarray, bool]:
    """(d, on_boundary) minimising g'd + 1/2 d'Hd over ||d|| <= delta, to relative ``rtol``
    on ||d|| = delta, including the hard case (Moré & Sorensen 1983)."""
    n = g.size
    if n == 0:
        return np.zeros(0), False
    L, info = dpotrf(H, lower=1, clean=0)
    if info == 0:
        p, info = dpotrs(L, -g, lower=1)
        if info == 0 and float(p @ p) <= delta * delta:
            return p, False
    w, Q = np.linalg.eigh(H)
    gt = Q.T @ g
    lmin = float(w[0])
    scale = max(1.0, float(np.max(np.abs(w))))
    lo = max(0.0, -lmin)
    gnorm = _norm(g)
    if gnorm == 0.0:
        # only curvature: move along the most negative eigenvector (or stay at a minimiser)
        return (delta * Q[:, 0], True) if lmin < 0 else (np.zeros(n), False)
    near = np.abs(w - lmin) <= 1e-12 * scale
    if lmin <= 0 and _norm(gt[near]) <= 1e-12 * gnorm:
        # hard case candidate: sigma = -lmin, complete with the eigenvector to the boundary
        denom = np.where(near, 1.0, w + lo)
        p = np.where(near, 0.0, -gt / denom)
        pn = _norm(p)
        if pn <= delta:
            p[np.flatnonzero(near)[0]] += math.sqrt(max(delta * delta - pn * pn, 0.0))
            return Q @ p, True
    sig_lo, sig_hi = lo, lo + gnorm / delta
    sig = sig_hi
    for _ in range(200):
        den = w + sig
        if np.any(den <= 0):
            sig = 0.5 * (sig_lo + sig_hi)
            continue
        p = gt / den
        pn = _norm(p)
        if abs(pn - delta) <= rtol * delta:
            break
        if pn > delta:
            sig_lo = sig
        else:
            sig_hi = sig
        qn2 = float(np.sum(p * p / den))
        new = sig + (pn * pn / qn2) * (pn - delta) / delta  # Moré-Sorensen Newton step
        sig = new if sig_lo < new < sig_hi else 0.5 * (sig_lo + sig_hi)
        if sig_hi - sig_lo <= 1e-15 * max(1.0, sig_hi):
            break
    return -(Q @ (gt / (w + sig))), True


class _DenseChol:
    """(H + sigma I) = L L' by LAPACK dpotrf; None when not positive definite."""

    def __init__(self, H: np.ndarray):
        self.H = H
        self.eye = np.eye(H.shape[0])

    def __call__(self, sig: float) -> _DenseChol | None:
        L, info = dpotrf(self.H + sig * self.eye, lower=1, clean=0)
        if info != 0:
            return None
        self.L = L
        return self

    def solve(self, b: np.ndarray) -> np.ndarray:
        return dpotrs(self.L, b, lower=1)[0]


class _SparseLDL:
    """(H + sigma I) factorized by SuperLU in symmetric mode with diagonal pivoting, so that
    the signs of U's diagonal are the inertia (Sylvester): positive definite iff all are
    positive and no off-diagonal pivot was taken. scipy has no sparse Cholesky; this is the
    standard way to get a definiteness test from splu."""

    def __init__(self, H: sp.spmatrix):
        self.H = sp.csc_matrix(H)
        self.eye = sp.identity(H.shape[0], format="csc")

    def __call__(self, sig: float) -> _SparseLDL | None:
        try:
            lu = spla.splu((self.H + sig * self.eye).tocsc(), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular
            return None
        d = lu.U.diagonal()
        if not (np.all(d > 0) and np.all(np.isfinite(d))
                and np.array_equal(lu.perm_r, lu.perm_c)):
            return None
        self.lu = lu
        return self

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.lu.solve(b)


def trs_more_sorensen(H: np.ndarray | sp.spmatrix, g: np.ndarray, delta: float,
                      rtol: float = 0.05, maxit: int = 40) -> tuple[np.ndarray, bool]:
    """Moré & Sorensen (1983) with factorizations only (no eigenvalues): safeguarded Newton on
    ``1/||d(sigma)|| = 1/delta`` within Gershgorin-type bounds [sigma_L, sigma_U]; "nearly
    exact" (``| ||d|| - delta | <= rtol delta``). The hard case is not treated specially: the
    safeguards then return the best boundary-scaled step found, which is still a sufficient
    model decrease for the line search."""
    n = g.size
    if n == 0:
        return np.zeros(0), False
    factor = _DenseChol(H) if isinstance(H, np.ndarray) else _SparseLDL(H)
    if isinstance(H, np.ndarray):
        diag = np.diag(H)
        hnorm = float(np.max(np.sum(np.abs(H), axis=1)))
    else:
        diag = H.diagonal()
        hnorm = float(abs(H).sum(axis=1).max())
    gn = _norm(g)
    sig_l = max(0.0, -float(diag.min()), gn / delta - hnorm)
    sig_u = max(0.0, gn / delta + hnorm)
    sig = 0.0 if sig_l == 0.0 else sig_l
    best: np.ndarray | None = None
    best_q = math.inf

    def consider(p: np.ndarray) -> None:
        nonlocal best, best_q
        pn = _norm(p)
        if pn > delta:
            p = p * (delta / pn)
        q = float(g @ p) + 0.5 * float(p @ (H @ p))
        if q < best_q:
            best, best_q = p, q

    for _ in range(maxit):
        F = factor(sig)
        if F is None:
            sig_l = max(sig_l, sig)
            sig = max(math.sqrt(sig_l * sig_u), sig_l + 0.01 * (sig_u - sig_l)) \
                if sig_u > sig_l else 2.0 * sig_l + 1e-12 * max(1.0, hnorm)
            sig_u = max(sig_u, sig)
            continue
        p = F.solve(-g)
        pn = _norm(p)
        if pn <= delta and sig == 0.0:
            return p, False
        consider(p)
        if abs(pn - delta) <= rtol * delta:
            break
        if pn < delta:
            sig_u = sig
        else:
            sig_l = sig
        w = F.solve(p)
        qn2 = float(p @ w)
        new = sig + (pn * pn / max(qn2, 1e-300)) * (pn - delta) / delta
        if not (sig_l < new < sig_u):
            new = max(math.sqrt(sig_l * sig_u), sig_l + 0.01 * (sig_u - sig_l))
        sig = new
        if sig_u - sig_l <= 1e-12 * max(1.0, sig_u):
            break
    if best is None:  # nothing factorized: a steepest-descent step to the boundary
        return -g * (delta / max(gn, 1e-300)), True
    return best, True


def trs_sparse(H: sp.spmatrix, g: np.ndarray, delta: float, rtol: float = 0.05,
               maxit: int = 40) -> tuple[np.ndarray, bool]:
    """The sparse trust-region subproblem (Moré-Sorensen with SuperLU, see above)."""
    return trs_more_sorensen(sp.csc_matrix(H), g, delta, rtol, maxit)


class ActiveSetInner(InnerSolver):
    """Active-set trust-region Newton with a projected line search (module docstring)."""

    name = "active-set"
    #: largest epsilon of the epsilon-active set (Bertsekas 1982)
    EPS0 = 1e-3
    #: acceptance ratio of the bent trust-region step, and the radius update thresholds
    ETA, ETA_BAD, ETA_GOOD = 1e-4, 0.25, 0.75
    #: Armijo constant and backtracking factor of the projected line search
    ARMIJO, BACKTRACK, MAX_LS = 1e-4, 0.5, 40
    DELTA_MAX = 1e10

    def __init__(self, model: ALModel):
        super().__init__(model)
        self.delta: float | None = None
        self._l, self._u = model.lbx, model.ubx

    def _free_step(self, B: np.ndarray | sp.csr_matrix, g: np.ndarray, free: np.ndarray,
                   delta: float) -> tuple[np.ndarray, float]:
        idx = np.flatnonzero(free)
        if idx.size == 0:
            return np.zeros(g.size), 0.0
        Bf = B[idx][:, idx]
        gf = g[idx]
        if isinstance(Bf, np.ndarray) and idx.size <= DENSE_TRS_MAX:
            df, _ = trs_dense(Bf, gf, delta)
        else:
            df, _ = trs_more_sorensen(Bf, gf, delta)
        d = np.zeros(g.size)
        d[idx] = df
        return d, _norm(df)

    def solve(self, x: np.ndarray, omega: float, max_iter: int, deadline: float,
              on_iter: IterCallback) -> tuple[np.ndarray, InnerStats]:
        model = self.model
        l, u = self._l, self._u
        phi, g = model.obj_grad(x)
        pgv = model.pg_vector(x, g)
        pgn = float(np.abs(pgv).max()) if pgv.size else 0.0
        # the radius carries over from the previous outer iteration, but never below the
        # projected gradient's length (TRON's initial radius): a radius that collapsed in a
        # stalled solve must not stall every later one
        self.delta = max(self.delta or 0.0, _norm(pgv), 1e-12)
        it = 0
        status = "max_inner"
        eps10 = 10.0 * np.finfo(float).eps
        noise = 0
        while True:
            stop = trust_region_stop(pgn, omega, it, max_iter, deadline, self.delta, x)
            if stop:
                status = stop
                break
            it += 1
            eps = min(self.EPS0, pgn)
            binding = ((x - l <= eps) & (g > 0)) | ((u - x <= eps) & (g < 0))
            B = model.hess(x)
            d, dfn = self._free_step(B, g, ~binding, self.delta)
            d[binding] = -g[binding]
            xt = np.minimum(np.maximum(x + d, l), u)
            s = xt - x
            gs = float(g @ s)
            pred = -(gs + 0.5 * float(s @ (B @ s)))
            phit = model.obj(xt)
            ared = phi - phit
            tiny = eps10 * max(1.0, abs(phi))
            accepted = False
            if pred <= tiny and abs(ared) <= tiny and gs <= 0:
                accepted = True  # round-off level: the ratio means nothing
                noise += 1
            elif pred > 0 and ared >= self.ETA * pred:
                noise = 0
                rho = ared / pred
                if rho > self.ETA_GOOD and dfn >= 0.99 * self.delta:
                    self.delta = min(2.0 * self.delta, self.DELTA_MAX)
                elif rho < self.ETA_BAD:
                    self.delta = max(0.25 * self.delta, 0.5 * dfn) if dfn > 0 else \
                        0.25 * self.delta
                accepted = True
            else:
                noise = 0
                a = 1.0
                for _ in range(self.MAX_LS):
                    a *= self.BACKTRACK
                    xt = np.minimum(np.maximum(x + a * d, l), u)
                    s = xt - x
                    gs = float(g @ s)
                    if gs >= 0:
                        continue
                    phit = model.obj(xt)
                    if phit <= phi + self.ARMIJO * gs:
                        accepted = True
                        break
                self.delta = max(a * dfn, 1e-3 * self.delta) if accepted and dfn > 0 \
                    else 0.25 * self.delta
            if accepted:
                x = xt
                phi, g = model.obj_grad(x)
                pgn = float(np.abs(model.pg_vector(x, g)).max())
            on_iter(x, pgn)
            if noise >= 5 and pgn > omega:
                status = "stalled"
                break
        return x, InnerStats(status, it, 0, pgn)
