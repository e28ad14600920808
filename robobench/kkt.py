"""Solver-independent verification of a returned point.

The harness never trusts a solver's own status: every returned point is checked here against
the first-order (KKT) conditions of the transcribed NLP, using the uncounted ``*_raw``
evaluators so that checking costs the solver nothing. Nothing in this module imports a solver.

Measures (all max-norms)::

    inf_pr         max violation of lbx <= x <= ubx and lbg <= g(x) <= ubg
    inf_pr_scaled  each violation divided by max(1, |bound|)
    stationarity   ||grad f + J' lam_g + lam_x||, with the returned multipliers; when none are
                   returned, or they fail, with sign-constrained least-squares multipliers on
                   the active set (``stationarity_source`` says which were used)
    complementarity  max over inequality rows and bounds of |lam_i| * distance to the bound the
                   sign of lam_i points at (|lam_i| when that bound is infinite: a wrong sign)
    mpcc_residual  max_k |min(G_k, H_k)| over the declared complementarity pairs

Default tolerances (:class:`Tolerances`): 1e-6 on scaled primal infeasibility, on scaled
stationarity and on scaled complementarity. Stationarity is scaled by
``max(1, ||grad f||, ||lam||_1 / (100 (n + m)))`` (Ipopt's s_d with s_max = 100) so that a
degenerate problem's large multipliers do not make a correct point fail; complementarity by
``max(1, ||lam||)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import lsq_linear

from robobench.nlp import NLP


@dataclass(frozen=True)
class Tolerances:
    """What 'verified' means; studies may override any of them."""

    primal: float = 1e-6
    dual: float = 1e-6
    complementarity: float = 1e-6
    #: a constraint counts as active for least-squares multipliers within this scaled distance
    active: float = 1e-5


@dataclass
class Verification:
    verified: bool
    reason: str
    inf_pr: float
    inf_pr_scaled: float
    stationarity: float
    stationarity_scaled: float
    stationarity_source: str
    complementarity: float
    complementarity_scaled: float
    mpcc_residual: float
    f: float
    lam_g: np.ndarray | None
    lam_x: np.ndarray | None
    #: stationarity with the solver's own multipliers (nan if none were returned)
    stationarity_returned: float = float("nan")

    def as_row(self) -> dict[str, object]:
        return {"verified": bool(self.verified), "verify_reason": self.reason,
                "inf_pr": self.inf_pr, "inf_pr_scaled": self.inf_pr_scaled,
                "stationarity": self.stationarity,
                "stationarity_scaled": self.stationarity_scaled,
                "stationarity_source": self.stationarity_source,
                "stationarity_returned": self.stationarity_returned,
                "complementarity": self.complementarity,
                "complementarity_scaled": self.complementarity_scaled,
                "mpcc_residual": self.mpcc_residual}


def _violation(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    viol = np.maximum(0.0, np.maximum(lo - v, v - hi))
    scale = np.maximum(1.0, np.where(v < lo, np.abs(lo), np.where(v > hi, np.abs(hi), 1.0)))
    return viol, viol / scale


def _comp(lam: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """|lam| times the distance to the bound its sign selects (|lam| if that bound is infinite)."""
    eq = lo == hi
    d_up = np.where(np.isfinite(hi), np.abs(hi - v), np.inf)
    d_lo = np.where(np.isfinite(lo), np.abs(v - lo), np.inf)
    dist = np.where(lam > 0, d_up, d_lo)
    finite = np.isfinite(dist)
    out = np.abs(lam) * np.where(finite, dist, 1.0)
    return np.where(eq, 0.0, out)


def _lsq_multipliers(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray,
                     J: sp.csr_matrix, tol: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """Sign-constrained least-squares multipliers on the active set.

    Solves min ||grad + J_A' lam_A + lam_xA||^2 with lam >= 0 for active upper bounds, <= 0 for
    active lower bounds, free for equalities; inactive constraints get zero multipliers.
    """
    n, m = nlp.n, nlp.m

    def active(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        at_lo = np.isfinite(lo) & (np.abs(v - lo) <= tol.active * np.maximum(1.0, np.abs(lo)))
        at_hi = np.isfinite(hi) & (np.abs(hi - v) <= tol.active * np.maximum(1.0, np.abs(hi)))
        return at_lo, at_hi

    glo, ghi = active(gx, nlp.lbg, nlp.ubg)
    xlo, xhi = active(x, nlp.lbx, nlp.ubx)
    eq = nlp.lbg == nlp.ubg
    grow = np.flatnonzero(eq | glo | ghi)
    xrow = np.flatnonzero(xlo | xhi)
    lower = np.concatenate([np.where(eq[grow] | glo[grow], -np.inf, 0.0),
                            np.where(xlo[xrow], -np.inf, 0.0)])
    upper = np.concatenate([np.where(eq[grow] | ghi[grow], np.inf, 0.0),
                            np.where(xhi[xrow], np.inf, 0.0)])
    lam_g = np.zeros(m)
    lam_x = np.zeros(n)
    k = grow.size + xrow.size
    if k == 0:
        return lam_g, lam_x
    E = sp.csr_matrix((np.ones(xrow.size), (xrow, np.arange(xrow.size))), shape=(n, xrow.size))
    A = sp.hstack([J[grow].T, E]).tocsr()
    if n * k <= 4_000_000:
        sol = lsq_linear(A.toarray(), -grad, bounds=(lower, upper), method="bvls"
                         if k <= 200 else "trf", tol=1e-14, max_iter=2000)
    else:
        sol = lsq_linear(A, -grad, bounds=(lower, upper), lsq_solver="lsmr", tol=1e-12,
                         max_iter=5000)
    lam_g[grow] = sol.x[: grow.size]
    lam_x[xrow] = sol.x[grow.size:]
    return lam_g, lam_x


def _dual_measures(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray,
                   J: sp.csr_matrix, lam_g: np.ndarray, lam_x: np.ndarray
                   ) -> tuple[float, float, float, float]:
    r = grad + (J.T @ lam_g if nlp.m else 0.0) + lam_x
    stat = float(np.max(np.abs(r))) if r.size else 0.0
    lam_norm1 = float(np.sum(np.abs(lam_g)) + np.sum(np.abs(lam_x)))
    s_d = max(1.0, float(np.max(np.abs(grad))) if grad.size else 0.0,
              lam_norm1 / (100.0 * (nlp.n + nlp.m)))
    comp = 0.0
    if nlp.m:
        comp = float(np.max(_comp(lam_g, gx, nlp.lbg, nlp.ubg), initial=0.0))
    comp = max(comp, float(np.max(_comp(lam_x, x, nlp.lbx, nlp.ubx), initial=0.0)))
    lam_max = max(float(np.max(np.abs(lam_g), initial=0.0)),
                  float(np.max(np.abs(lam_x), initial=0.0)))
    return stat, stat / s_d, comp, comp / max(1.0, lam_max)


def verify(nlp: NLP, x: np.ndarray | None, lam_g: np.ndarray | None = None,
           lam_x: np.ndarray | None = None, tol: Tolerances = Tolerances()) -> Verification:
    """Check a point against the KKT conditions of ``nlp``; never raises on bad solver output."""
    nan = float("nan")
    if x is None or np.asarray(x).shape != (nlp.n,) or not np.all(np.isfinite(x)):
        return Verification(False, "no finite point of the right size", nan, nan, nan, nan,
                            "none", nan, nan, nan, nan, None, None)
    x = np.asarray(x, float)
    try:
        fx = nlp.f_raw(x)
        gx = nlp.g_raw(x)
        grad = nlp.grad_raw(x)
        J = nlp.jac_raw(x)
    except Exception as exc:  # an evaluation failure at the returned point is a failed check
        return Verification(False, f"evaluation failed: {exc}", nan, nan, nan, nan, "none",
                            nan, nan, nan, nan, None, None)
    if not (np.isfinite(fx) and np.all(np.isfinite(gx)) and np.all(np.isfinite(grad))):
        return Verification(False, "non-finite f, g or gradient at the point", nan, nan, nan,
                            nan, "none", nan, nan, nan, fx, None, None)
    vx, sx = _violation(x, nlp.lbx, nlp.ubx)
    vg, sg = _violation(gx, nlp.lbg, nlp.ubg)
    inf_pr = float(max(np.max(vx, initial=0.0), np.max(vg, initial=0.0)))
    inf_pr_s = float(max(np.max(sx, initial=0.0), np.max(sg, initial=0.0)))
    mpcc = nlp.comp_residual(x)

    candidates = []
    stat_ret = nan
    if lam_g is not None or lam_x is not None:
        lg = np.zeros(nlp.m) if lam_g is None else np.asarray(lam_g, float).reshape(-1)
        lx = np.zeros(nlp.n) if lam_x is None else np.asarray(lam_x, float).reshape(-1)
        if lg.shape == (nlp.m,) and lx.shape == (nlp.n,) and np.all(np.isfinite(lg)) \
                and np.all(np.isfinite(lx)):
            meas = _dual_measures(nlp, x, gx, grad, J, lg, lx)
            stat_ret = meas[0]
            candidates.append(("returned", lg, lx, meas))
    ok_ret = bool(candidates) and candidates[0][3][1] <= tol.dual \
        and candidates[0][3][3] <= tol.complementarity
    if not ok_ret:
        lg, lx = _lsq_multipliers(nlp, x, gx, grad, J, tol)
        candidates.append(("lsq", lg, lx, _dual_measures(nlp, x, gx, grad, J, lg, lx)))
    # prefer the candidate that passes; among equals the solver's own multipliers
    best = min(candidates, key=lambda c: (not (c[3][1] <= tol.dual
                                               and c[3][3] <= tol.complementarity), c[3][1]))
    source, lg, lx, (stat, stat_s, comp, comp_s) = best
    reasons = []
    if inf_pr_s > tol.primal:
        reasons.append(f"primal infeasibility {inf_pr_s:.2e} > {tol.primal:g}")
    if stat_s > tol.dual:
        reasons.append(f"stationarity {stat_s:.2e} > {tol.dual:g}")
    if comp_s > tol.complementarity:
        reasons.append(f"complementarity {comp_s:.2e} > {tol.complementarity:g}")
    return Verification(not reasons, "; ".join(reasons) or "ok", inf_pr, inf_pr_s, stat,
                        stat_s, source, comp, comp_s, mpcc, fx, lg, lx, stat_ret)
