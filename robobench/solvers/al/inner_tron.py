"""TRON: Lin & Moré's projected trust-region Newton method for bound-constrained problems.

C.-J. Lin and J. J. Moré, "Newton's method for large bound-constrained optimization problems",
SIAM J. Optim. 9(4):1100-1127, 1999 (the TRON Fortran code). One iteration at x, with the
model ``q(s) = g's + 1/2 s'Bs`` built on the exact generalized Hessian of phi (model.py):

1. *Generalized Cauchy point* (``dcauchy``): ``s(a) = P(x - a g) - x`` with ``a`` found by
   backtracking (x0.1) or extrapolation (x10, up to the last breakpoint) from the previous
   iteration's ``a``, until ``q(s) <= mu0 g's`` and ``||s|| <= Delta``.
2. *Subspace minimisation* (``dspcg``): on the variables free at the Cauchy point, a
   (preconditioned) Steihaug conjugate gradient solves the trust-region subproblem, then a
   projected search (``dprsrch``) along its direction bends onto the box; when that search
   activates a new bound, the CG is restarted on the smaller face. With ``direct=True`` the
   Newton step of the face is tried first from one factorization (LAPACK Cholesky for dense
   models, SuperLU with its inertia for sparse ones): when ``B_FF`` is positive definite and
   the step is inside the trust region it is exactly the point CG would converge to.
3. *Ratio test and radius update* as in TRON: ``rho = ared / pred`` where ``ared`` is the
   decrease of phi, i.e. of ``L_A`` *after the magic step* (which only adds decrease, Orban's
   NLP.py), summed term by term (model.py ``reduction``), and ``pred = -q(s)`` the model's;
   accept for ``rho > eta0``. When both are at round-off level, the step is accepted if it
   reduces the projected gradient (Conn, Gould & Toint, *Trust-Region Methods*, 17.4).

``hessian="pd"`` (default): the curvature term of ``B`` uses the primal-dual multiplier
estimate ``lam - mu r_lin`` of the last accepted step (model.py ``linearized_multipliers``)
instead of ``lam - mu r(x)``, whose error ``mu O(||d||^2)`` spoils the model at large ``mu``.

Preconditioners (``precond``): ``none``; ``diag`` (|diag B|, floored); ``ichol``: a Cholesky
factorization of ``B_FF + tau I`` with Lin & Moré's shift strategy for dense problems, and
scipy's incomplete LU (spilu) of the same shifted matrix for sparse ones. With a
preconditioner M the CG trust region is ``||w||_M <= Delta``, tracked by the recurrences of
Conn, Gould & Toint, *Trust-Region Methods* (2000), section 7.5.

Implementation note: the CG runs in the full space with a 0/1 mask for the free variables,
which avoids slicing a sparse matrix at every face; products are ``mask * (B @ (mask * d))``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpotrf, dpotrs

from robobench.solvers.al.inner import (
    InnerSolver,
    InnerStats,
    IterCallback,
    trust_region_stop,
)
from robobench.solvers.al.model import ALModel
from robobench.solvers.al.tron_cg import (
    CG_BOUNDARY,
    CG_CONVERGED,
    CG_NEGCURV,
    Precond,
    sparse_spd_solve,
    steihaug,
)


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def _amax(v: np.ndarray) -> float:
    return float(np.abs(v).max()) if v.size else 0.0


class TronInner(InnerSolver):
    """Projected trust-region Newton-CG (module docstring). Constants are TRON's."""

    name = "tron"
    #: sufficient decrease (Cauchy point, projected search), Lin & Moré (1999) mu0
    MU0 = 0.01
    #: Cauchy search backtracking / extrapolation factors (dcauchy's interpf, extrapf)
    INTERPF, EXTRAPF = 0.1, 10.0
    #: projected search backtracking (dprsrch's interpf)
    PRS_INTERPF = 0.5
    #: ratio thresholds and radius factors (dtron's eta0..2, sigma1..3)
    ETA0, ETA1, ETA2 = 1e-4, 0.25, 0.75
    SIGMA1, SIGMA2, SIGMA3 = 0.25, 0.5, 4.0
    #: cap on Cauchy and projected-search trial steps (a loop always has a limit)
    MAX_SEARCH = 60
    #: consecutive round-off-level iterations before the inner solve is declared stalled
    MAX_NOISE = 5
    #: a round-off-level step must cut the projected gradient by this factor to count as
    #: progress
    NOISE_PROGRESS = 0.9

    def __init__(self, model: ALModel, precond: str = "none", direct: bool = True,
                 hessian: str = "pd"):
        super().__init__(model)
        self.pd = hessian == "pd"
        self.y_h: np.ndarray | None = None
        self.precond = precond
        self.direct = bool(direct)
        self.direct_steps = 0
        self.delta: float | None = None
        self.alpha_c = 1.0
        self._first = True
        self._l, self._u = model.lbx, model.ubx
        self._inf = np.full(model.n, np.inf)

    # ---------------------------------------------------------------- Cauchy point
    def _cauchy(self, x: np.ndarray, g: np.ndarray, B: np.ndarray | sp.csr_matrix,
                delta: float) -> np.ndarray:
        """Generalized Cauchy point x + s(a), s(a) = P(x - a g) - x (TRON's dcauchy)."""
        l, u = self._l, self._u
        mu0 = self.MU0
        delta2 = delta * delta

        def trial(a: float) -> tuple[np.ndarray, bool]:
            xc = np.minimum(np.maximum(x - a * g, l), u)
            s = xc - x
            gs = float(g @ s)
            return xc, (float(s @ s) <= delta2 and gs + 0.5 * float(s @ (B @ s)) <= mu0 * gs)

        a = self.alpha_c
        xc, ok = trial(a)
        if not ok:
            for _ in range(self.MAX_SEARCH):
                a *= self.INTERPF
                xc, ok = trial(a)
                if ok:
                    break
        else:
            # breakpoints: the step beyond which x_i - a g_i stays on its bound; extrapolating
            # past the last one cannot change the projected path
            brpt = np.divide(x - u, g, out=np.zeros_like(x), where=g < 0)
            np.divide(x - l, g, out=brpt, where=g > 0)
            brptmax = float(brpt.max()) if brpt.size else 0.0
            for _ in range(self.MAX_SEARCH):
                if a > brptmax:
                    break
                xt, okt = trial(a * self.EXTRAPF)
                if not okt:
                    break
                a *= self.EXTRAPF
                xc = xt
        self.alpha_c = a
        return xc

    # ---------------------------------------------------------------- projected search
    def _prsrch(self, xc: np.ndarray, w: np.ndarray, gq: np.ndarray,
                B: np.ndarray | sp.csr_matrix) -> np.ndarray:
        """Projected search P(xc + a w), a = 1, 1/2, ... (TRON's dprsrch): sufficient decrease
        of the model, never below the first breakpoint."""
        l, u = self._l, self._u
        brptmin = -1.0  # computed on the first backtrack only
        a = 1.0
        mu0 = self.MU0
        xt = xc
        for _ in range(self.MAX_SEARCH):
            xt = np.minimum(np.maximum(xc + a * w, l), u)
            d = xt - xc
            gd = float(gq @ d)
            if gd + 0.5 * float(d @ (B @ d)) <= mu0 * gd:
                break
            if brptmin < 0:
                bp = np.divide(u - xc, w, out=self._inf.copy(), where=w > 0)
                np.divide(l - xc, w, out=bp, where=w < 0)
                bp = bp[bp > 0]
                brptmin = float(bp.min()) if bp.size else math.inf
            a *= self.PRS_INTERPF
            if a <= brptmin:
                break
        if a < 1.0 and 0 <= brptmin and a < brptmin:
            xt = np.minimum(np.maximum(xc + brptmin * w, l), u)
        return xt

    # ---------------------------------------------------------------- direct face step
    def _direct(self, B: np.ndarray | sp.csr_matrix, free: np.ndarray, gqf: np.ndarray,
                delta: float) -> np.ndarray | None:
        """The Newton step on the face, -B_FF^-1 g_F, when B_FF is positive definite and the
        step lies inside the trust region; None otherwise (then Steihaug CG runs).

        This is the point Steihaug CG converges to in that case, obtained with one
        factorization (dense LAPACK Cholesky, or sparse SuperLU with its inertia) instead of
        up to n_free Python-level CG iterations, which on ill-conditioned faces at large mu
        hit their cap and stop at a poor step.
        """
        idx = np.flatnonzero(free)
        if isinstance(B, np.ndarray):
            Bf = B[idx][:, idx]
            L, info = dpotrf(Bf, lower=1, clean=0)  # raw LAPACK: 6 us instead of 25 us
            if info != 0:
                return None
            wf, info = dpotrs(L, -gqf[idx], lower=1)
            if info != 0:
                return None
        else:
            wf = sparse_spd_solve(B, idx, -gqf[idx])
            if wf is None:
                return None
        if not float(wf @ wf) <= delta * delta:
            return None
        w = np.zeros(B.shape[0])
        w[idx] = wf
        return w

    # ---------------------------------------------------------------- subspace CG
    def _subspace(self, x: np.ndarray, xc: np.ndarray, g: np.ndarray,
                  B: np.ndarray | sp.csr_matrix, delta: float, rtol: float
                  ) -> tuple[np.ndarray, int]:
        """TRON's dspcg: CG on the face of the Cauchy point, restarted on a smaller face each
        time the projected search adds an active bound; ends on the trust-region boundary,
        negative curvature, a small free gradient or an unchanged face."""
        l, u = self._l, self._u
        cg = 0
        free = (xc > l) & (xc < u)
        gq = g + B @ (xc - x)
        fm = free.astype(float)
        gqf = gq * fm
        gfnorm0 = _norm(gqf)
        for face in range(x.size + 1):
            nfree = int(free.sum())
            if nfree == 0:
                break
            if face:
                fm = free.astype(float)
                gqf = gq * fm
            gfn = _norm(gqf)
            if gfn <= rtol * gfnorm0 or gfn == 0.0:
                break
            w = self._direct(B, free, gqf, delta) if self.direct else None
            if w is not None:
                info = CG_CONVERGED
                self.direct_steps += 1
            else:
                pre = Precond(self.precond, B, free)
                w, info, k = steihaug(B, fm, gqf, delta, rtol * gfn, nfree + 5, pre)
                cg += k
            xc = self._prsrch(xc, w, gq, B)
            gq = g + B @ (xc - x)
            new_free = (xc > l) & (xc < u)
            if info == CG_BOUNDARY or info == CG_NEGCURV or np.array_equal(new_free, free):
                break
            free = new_free
        return xc, cg

    # ---------------------------------------------------------------- driver
    def solve(self, x: np.ndarray, omega: float, max_iter: int, deadline: float,
              on_iter: IterCallback) -> tuple[np.ndarray, InnerStats]:
        model = self.model
        phi, g = model.obj_grad(x)
        pgv = model.pg_vector(x, g)
        pgn = _amax(pgv)
        # the radius carries over from the previous outer iteration, but never below the
        # projected gradient's length (TRON's initial radius): a radius that collapsed in a
        # stalled solve must not stall every later one
        self.delta = max(self.delta or 0.0, _norm(pgv), 1e-12)
        it = cg_total = noise = 0
        status = "max_inner"
        eps10 = 10.0 * np.finfo(float).eps
        while True:
            delta = self.delta
            stop = trust_region_stop(pgn, omega, it, max_iter, deadline, delta, x)
            if stop:
                status = stop
                break
            B = model.hess(x, self.y_h if self.pd else None)
            xc = self._cauchy(x, g, B, delta)
            xt, k = self._subspace(x, xc, g, B, delta, min(0.1, math.sqrt(pgn)))
            cg_total += k
            it += 1
            s = xt - x
            snorm = _norm(s)
            if snorm == 0.0:
                self.delta = self.SIGMA1 * delta
                on_iter(x, pgn)
                continue
            gs = float(g @ s)
            prered = -(gs + 0.5 * float(s @ (B @ s)))
            phit = model.obj(xt)
            actred = model.reduction(x, xt)
            tiny = eps10 * max(1.0, abs(phi))
            if prered <= tiny and abs(actred) <= tiny:
                # both reductions at round-off level: the ratio means nothing. Judge the step
                # by the projected gradient instead (Conn, Gould & Toint, Trust-Region
                # Methods, section 17.4): near a minimiser Newton's step reduces it even when
                # phi cannot resolve the decrease. Give up after a few steps without progress.
                pgt = _amax(model.pg_vector(xt, model.grad(xt)))
                accept = pgt < pgn
                noise = noise + 1 if pgt > self.NOISE_PROGRESS * pgn else 0
                if not accept:
                    self.delta = self.SIGMA2 * min(delta, snorm)
            else:
                noise = 0
                if self._first:  # TRON: the first step calibrates the initial radius
                    delta = min(delta, snorm)
                    self._first = False
                dphi = phit - phi - gs
                alpha = self.SIGMA3 if dphi <= 0 else max(self.SIGMA1, -0.5 * gs / dphi)
                if not actred >= self.ETA0 * prered:  # also catches NaN
                    delta = min(max(alpha, self.SIGMA1) * snorm, self.SIGMA2 * delta)
                elif actred < self.ETA1 * prered:
                    delta = max(self.SIGMA1 * delta, min(alpha * snorm, self.SIGMA2 * delta))
                elif actred < self.ETA2 * prered:
                    delta = max(self.SIGMA1 * delta, min(alpha * snorm, self.SIGMA3 * delta))
                else:
                    delta = max(delta, min(alpha * snorm, self.SIGMA3 * delta))
                self.delta = delta
                accept = prered > 0 and actred > self.ETA0 * prered
            if accept:
                if self.pd:
                    self.y_h = model.linearized_multipliers(x, s)
                x = xt
                phi, g = model.obj_grad(x)
                pgn = _amax(model.pg_vector(x, g))
            on_iter(x, pgn)
            if noise >= self.MAX_NOISE and pgn > omega:
                status = "stalled"
                break
        return x, InnerStats(status, it, cg_total, pgn)
