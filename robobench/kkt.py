"""Solver-independent verification of a returned point.

The harness never trusts a solver's own status: every returned point is checked here against
the first-order (KKT) conditions of the transcribed NLP and, at points that pass, a
second-order test (robobench/second_order.py), using the uncounted ``*_raw`` evaluators so
that checking costs the solver nothing. Nothing in this module imports a solver.

Measures (all max-norms)::

    inf_pr         max violation of lbx <= x <= ubx and of lbg <= g(x) <= ubg over every row
                   except the complementarity transcription rows (G*H = 0, G*H <= eps, ...)
    inf_pr_scaled  each of those violations divided by max(1, |bound|)
    mpcc_stationarity  on problems with pairs: strong, M, not or undecided (kkt_mpcc.py): a KKT
                   point of a transcription that is not M-stationary for the MPCC (a biactive
                   pair with multipliers of the wrong signs) fails
    mpcc_residual  max_k |min(G_k, H_k)| over the declared complementarity pairs: the
                   feasibility of the transcription rows is measured on the pairs themselves,
                   since G*H is quadratic in the distance to the complementarity set
                   (G = H = 2.2e-4 gives G*H = 5e-8, which a 1e-6 row test would accept)
    stationarity   ||grad f + J' lam_g + lam_x|| (:func:`stationarity_residual`), with the
                   returned multipliers; when none are returned, or they fail, with
                   sign-constrained least-squares multipliers on the active set
                   (``stationarity_source`` says which were used)
    complementarity  max over inequality rows and bounds of |lam_i| * slack to the bound the
                   sign of lam_i points at (zero beyond it: that is primal infeasibility;
                   |lam_i| when that bound is infinite: a wrong sign)

The rule (:class:`Tolerances`, defaults in brackets). A point is *verified* when all hold:

    inf_pr_scaled   <= primal [1e-6]      and  inf_pr          <= primal_abs [1e-4]
    stat / s_d      <= dual [1e-6]        and  stat            <= dual_abs [1e-4]
    comp / s_c      <= complementarity [1e-6]  and  comp       <= complementarity_abs [1e-4]
    mpcc_residual   <= mpcc [1e-6]        (problems with complementarity pairs only)
    M-stationarity of the MPCC (kkt_mpcc.py; pairs only; `undecided` above 6 biactive pairs)

    s_d = min(scale_max, max(1, ||grad f||_inf, ||(lam_g, lam_x)||_1 / (scale_max (n + m))))
    s_c = min(scale_max, max(1, ||(lam_g, lam_x)||_inf)),        scale_max = 100

The scales let a degenerate problem's large multipliers, or a steep objective, loosen the
scaled tests by at most ``scale_max`` (Ipopt's s_max = 100, used here as a cap, where Ipopt
lets s_d grow), and the absolute bounds (as Ipopt's dual_inf_tol, constr_viol_tol and
compl_inf_tol beside its scaled test) hold whatever the scales: no multiplier, however large,
and no single large gradient entry makes a wrong point pass. With the default tolerances the
absolute bounds coincide with ``tol * scale_max`` for stationarity and complementarity and bind
the primal test on rows whose bound exceeds 100 in magnitude; they become the binding test
whenever a study loosens the scaled tolerances.

The least-squares fallback (:func:`lsq_multipliers`) is sparse on large problems: one sparse
LU of a regularised augmented system per round of a bounded primal-dual active-set loop on the
multipliers' signs; when those multipliers fail, an exact sign-constrained fit (sparse TRF +
LSMR) is tried before the point is rejected, at points that pass the primal and MPCC tests
(elsewhere no multipliers could make them pass, and the exact fit is the costly part: minutes at
n ~ 5 000). Small problems (LSQ_DENSE_MAX_COLS active
constraints, LSQ_DENSE_MAX entries) use the exact dense BVLS directly. ``robobench
bench-verify`` measures it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import lsq_linear

from robobench.nlp import NLP


@dataclass(frozen=True)
class Tolerances:
    """What 'verified' means (the module docstring states the rule); studies may override."""

    primal: float = 1e-6
    dual: float = 1e-6
    complementarity: float = 1e-6
    #: absolute, unscaled bounds beside the scaled tests (Ipopt's constr_viol_tol, dual_inf_tol,
    #: compl_inf_tol)
    primal_abs: float = 1e-4
    dual_abs: float = 1e-4
    complementarity_abs: float = 1e-4
    #: the most a point's multipliers or gradient can loosen a scaled test (Ipopt's s_max)
    scale_max: float = 100.0
    #: the one MPCC residual tolerance: max_k |min(G_k, H_k)|
    mpcc: float = 1e-6
    #: a constraint counts as active for least-squares multipliers within this scaled distance
    active: float = 1e-5
    #: a multiplier counts as strongly active above this, relative to max(1, ||lam||_inf)
    strongly_active: float = 1e-6


#: The default tolerances, importable by the worker and the report (one home for the numbers).
DEFAULT_TOLERANCES = Tolerances()
MPCC_RESIDUAL_TOL = DEFAULT_TOLERANCES.mpcc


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
    #: residual of the MPCC's strong stationarity (kkt_mpcc.py; nan without pairs)
    mpcc_stationarity: float = float("nan")
    #: second-order test (robobench/second_order.py): pass, fail, degenerate or skipped
    second_order: str = "skipped"
    second_order_min_eig: float = float("nan")
    second_order_reason: str = "not run"

    def as_row(self) -> dict[str, object]:
        return {"verified": bool(self.verified), "verify_reason": self.reason,
                "inf_pr": self.inf_pr, "inf_pr_scaled": self.inf_pr_scaled,
                "stationarity": self.stationarity,
                "stationarity_scaled": self.stationarity_scaled,
                "stationarity_source": self.stationarity_source,
                "stationarity_returned": self.stationarity_returned,
                "complementarity": self.complementarity,
                "complementarity_scaled": self.complementarity_scaled,
                "mpcc_residual": self.mpcc_residual,
                "mpcc_stationarity": self.mpcc_stationarity,
                "second_order": self.second_order,
                "second_order_min_eig": self.second_order_min_eig,
                "second_order_reason": self.second_order_reason}


def stationarity_residual(nlp: NLP, x: np.ndarray, lam_g: np.ndarray | None,
                          lam_x: np.ndarray | None, grad: np.ndarray | None = None,
                          J: sp.spmatrix | None = None) -> np.ndarray:
    """grad f(x) + J(x)' lam_g + lam_x, the gradient of L = f + lam_g' g + lam_x' x.

    The one implementation: adapters use it for their trace rows, tests for their checks.
    ``grad`` and ``J`` may be passed when already evaluated (uncounted evaluators otherwise).
    """
    r = (nlp.grad_raw(x) if grad is None else grad).astype(float, copy=True)
    if lam_x is not None:
        r += lam_x
    if nlp.m and lam_g is not None:
        r += (nlp.jac_raw(x) if J is None else J).T @ lam_g
    return r


def stationarity(nlp: NLP, x: np.ndarray, lam_g: np.ndarray | None,
                 lam_x: np.ndarray | None) -> float:
    """max |grad f + J' lam_g + lam_x| (see :func:`stationarity_residual`)."""
    return float(np.max(np.abs(stationarity_residual(nlp, x, lam_g, lam_x)), initial=0.0))


def _violation(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    viol = np.maximum(0.0, np.maximum(lo - v, v - hi))
    scale = np.maximum(1.0, np.where(v < lo, np.abs(lo), np.where(v > hi, np.abs(hi), 1.0)))
    return viol, viol / scale


def _comp(lam: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """|lam| times the slack to the bound its sign selects (|lam| if that bound is infinite).

    The slack is the distance on the feasible side, zero beyond the bound (as Ipopt's slacks):
    a bound violated by 1e-8 is primal infeasibility, measured by inf_pr, not complementarity
    times whatever multiplier the bound carries."""
    eq = lo == hi
    d_up = np.where(np.isfinite(hi), np.maximum(0.0, hi - v), np.inf)
    d_lo = np.where(np.isfinite(lo), np.maximum(0.0, v - lo), np.inf)
    dist = np.where(lam > 0, d_up, d_lo)
    finite = np.isfinite(dist)
    out = np.abs(lam) * np.where(finite, dist, 1.0)
    return np.where(eq, 0.0, out)


def active_sets(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """(at lower bound, at upper bound) masks within the scaled distance ``tol``."""
    at_lo = np.isfinite(lo) & (np.abs(v - lo) <= tol * np.maximum(1.0, np.abs(lo)))
    at_hi = np.isfinite(hi) & (np.abs(hi - v) <= tol * np.maximum(1.0, np.abs(hi)))
    return at_lo, at_hi


#: proximal refinement steps of :func:`_regularised_lsq` (each one solve with the same LU)
LSQ_REFINE_STEPS = 5
#: rounds of the primal-dual active-set loop of :func:`_sign_lsq` (each one sparse LU)
LSQ_MAX_ROUNDS = 30
#: the exact method is dense BVLS up to this many active constraints and entries, else sparse
#: TRF + LSMR with at most LSQ_EXACT_MAX_ITER iterations
LSQ_DENSE_MAX_COLS = 300
LSQ_DENSE_MAX = 1_000_000
LSQ_EXACT_MAX_ITER = 500


def _regularised_lsq(A: sp.csc_matrix, b: np.ndarray, delta: float) -> np.ndarray:
    """argmin_y ||b + A y|| by one sparse LU of the regularised augmented system

        [ I    A       ] [ r]   [b]
        [ A'  -delta I ] [-y] = [0]        (r = b + A y, A' r + delta y = 0)

    which is quasi-definite, so it factors stably even when A is rank-deficient (the product
    rows of an MPCC make it so), with no dense work and no normal equations. The bias of the
    regularisation is removed by proximal refinement (iterated Tikhonov: each step solves for a
    correction with the same factors), which tends to the least-squares solution nearest 0."""
    n, k = A.shape
    K = sp.bmat([[sp.identity(n, format="csc"), A],
                 [A.T, -delta * sp.identity(k, format="csc")]], format="csc")
    lu = spla.splu(K, permc_spec="COLAMD")
    y = np.zeros(k)
    pad = np.zeros(k)
    for _ in range(1 + LSQ_REFINE_STEPS):
        y = y - lu.solve(np.concatenate([b + A @ y, pad]))[n:]
    return y


def _sign_lsq(A: sp.csc_matrix, b: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """argmin ||b + A y|| subject to sign_i y_i >= 0 (sign_i = 0: y_i free).

    The primal-dual active-set method (Hintermüller, Ito & Kunisch 2002, a semismooth Newton
    method): with mu = sign * A'(A y + b), a constrained y_i held at 0 is released when
    mu_i <= 0, a released one is held at 0 when it takes the wrong sign; each round solves the
    least-squares problem of the released columns (one sparse LU). It stops when the active
    set repeats or after LSQ_MAX_ROUNDS, returning the best sign-feasible iterate.
    """
    k = A.shape[1]
    col_scale = max(1.0, float(abs(A).max())) if A.nnz else 1.0
    delta = 1e-12 * col_scale**2
    held = np.zeros(k, bool)
    best, best_res = np.zeros(k), float(np.linalg.norm(b))
    seen: set[bytes] = set()
    for _ in range(LSQ_MAX_ROUNDS):
        y = np.zeros(k)
        free = np.flatnonzero(~held)
        if free.size:
            y[free] = _regularised_lsq(A[:, free], b, delta)
        z = sign * y
        y_ok = np.where(z < 0, 0.0, y)  # the iterate projected onto the signs
        res = float(np.linalg.norm(A @ y_ok + b))
        if res < best_res:
            best, best_res = y_ok, res
        mu = sign * (A.T @ (A @ y + b))
        new_held = (sign != 0) & np.where(held, mu > 0, z < 0)
        key = new_held.tobytes()
        if (new_held == held).all() or key in seen:
            break
        seen.add(key)
        held = new_held
    return best


def _exact_sign_lsq(A: sp.csc_matrix, b: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """The sign-constrained least squares by an exact method: dense BVLS for small problems
    (LSQ_DENSE_MAX_COLS, LSQ_DENSE_MAX), else scipy's sparse trust-region reflective with
    LSMR, bounded by LSQ_EXACT_MAX_ITER iterations."""
    lower = np.where(sign > 0, 0.0, -np.inf)
    upper = np.where(sign < 0, 0.0, np.inf)
    n, k = A.shape
    if k <= LSQ_DENSE_MAX_COLS and n * k <= LSQ_DENSE_MAX:
        return lsq_linear(A.toarray(), -b, bounds=(lower, upper), method="bvls", tol=1e-14,
                          max_iter=2000).x
    return lsq_linear(A.tocsr(), -b, bounds=(lower, upper), method="trf", lsq_solver="lsmr",
                      tol=1e-12, max_iter=LSQ_EXACT_MAX_ITER).x


def lsq_multipliers(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray,
                    J: sp.csr_matrix, tol: Tolerances = DEFAULT_TOLERANCES,
                    exact: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Sign-constrained least-squares multipliers on the active set.

    Seeks min ||grad + J_A' lam_A + lam_xA|| with lam >= 0 for active upper bounds, <= 0 for
    active lower bounds, free for equalities; inactive constraints get zero multipliers. A
    bounded primal-dual active-set loop (:func:`_sign_lsq`) solves a sparse regularised
    least-squares problem per round: fast, but not exact when the active constraints are
    dependent (MPCCs); ``exact=True`` uses :func:`_exact_sign_lsq` instead (kkt.verify does
    when the fast multipliers fail), and so do small problems (dense BVLS is cheaper there).
    Whatever comes out is then measured like any other multipliers, so a method that stops
    early can only make a true KKT point fail, never a wrong one pass.
    """
    n, m = nlp.n, nlp.m
    glo, ghi = active_sets(gx, nlp.lbg, nlp.ubg, tol.active)
    xlo, xhi = active_sets(x, nlp.lbx, nlp.ubx, tol.active)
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
    A = sp.hstack([J[grow].T, E]).tocsc()
    sign = (lower == 0).astype(float) - (upper == 0)
    small = k <= LSQ_DENSE_MAX_COLS and n * k <= LSQ_DENSE_MAX
    # small problems go straight to the exact dense method (cheaper than sparse set-up there)
    y = (_exact_sign_lsq if exact or small else _sign_lsq)(A, grad, sign)
    y = np.clip(y, lower, upper)
    lam_g[grow] = y[: grow.size]
    lam_x[xrow] = y[grow.size:]
    return lam_g, lam_x


@dataclass
class _Dual:
    stat: float
    stat_s: float
    comp: float
    comp_s: float

    def excess(self, tol: Tolerances) -> float:
        """The largest ratio of a measure to its tolerance (<= 1: passes)."""
        return max(self.stat_s / tol.dual, self.stat / tol.dual_abs,
                   self.comp_s / tol.complementarity, self.comp / tol.complementarity_abs)

    def passes(self, tol: Tolerances) -> bool:
        return self.excess(tol) <= 1.0


def _dual_measures(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray,
                   J: sp.csr_matrix, lam_g: np.ndarray, lam_x: np.ndarray,
                   tol: Tolerances) -> _Dual:
    r = stationarity_residual(nlp, x, lam_g, lam_x, grad, J)
    stat = float(np.max(np.abs(r), initial=0.0))
    lam_norm1 = float(np.sum(np.abs(lam_g)) + np.sum(np.abs(lam_x)))
    s_d = max(1.0, float(np.max(np.abs(grad), initial=0.0)),
              lam_norm1 / (tol.scale_max * (nlp.n + nlp.m)))
    comp = 0.0
    if nlp.m:
        comp = float(np.max(_comp(lam_g, gx, nlp.lbg, nlp.ubg), initial=0.0))
    comp = max(comp, float(np.max(_comp(lam_x, x, nlp.lbx, nlp.ubx), initial=0.0)))
    lam_max = max(float(np.max(np.abs(lam_g), initial=0.0)),
                  float(np.max(np.abs(lam_x), initial=0.0)))
    s_c = max(1.0, lam_max)
    return _Dual(stat, stat / min(tol.scale_max, s_d), comp, comp / min(tol.scale_max, s_c))


def _primal_measures(nlp: NLP, x: np.ndarray, gx: np.ndarray) -> tuple[float, float]:
    """(inf_pr, inf_pr_scaled) over bounds and rows, the complementarity rows excluded."""
    vx, sx = _violation(x, nlp.lbx, nlp.ubx)
    rows = slice(0, getattr(nlp, "comp_product_start", nlp.m))
    vg, sg = _violation(gx[rows], nlp.lbg[rows], nlp.ubg[rows])
    return (float(max(np.max(vx, initial=0.0), np.max(vg, initial=0.0))),
            float(max(np.max(sx, initial=0.0), np.max(sg, initial=0.0))))


def _failed(reason: str, f: float = float("nan")) -> Verification:
    nan = float("nan")
    return Verification(False, reason, nan, nan, nan, nan, "none", nan, nan, nan, f, None,
                        None, second_order_reason="no point to test")


def _returned_multipliers(nlp: NLP, lam_g: np.ndarray | None, lam_x: np.ndarray | None
                          ) -> tuple[np.ndarray, np.ndarray] | None:
    if lam_g is None and lam_x is None:
        return None
    lg = np.zeros(nlp.m) if lam_g is None else np.asarray(lam_g, float).reshape(-1)
    lx = np.zeros(nlp.n) if lam_x is None else np.asarray(lam_x, float).reshape(-1)
    if lg.shape != (nlp.m,) or lx.shape != (nlp.n,) or not (
            np.all(np.isfinite(lg)) and np.all(np.isfinite(lx))):
        return None
    return lg, lx


def _mpcc_stationarity(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray,
                       J: sp.csr_matrix, lam_g: np.ndarray, lam_x: np.ndarray,
                       tol: Tolerances, reasons: list[str]) -> str:
    """strong, M, not or undecided (kkt_mpcc.py); appends the reason when not."""
    from robobench.kkt_mpcc import M_SEARCH_MAX_BIACTIVE, m_stationary, strong_stationarity

    t = max(tol.mpcc, tol.active)
    ss = strong_stationarity(nlp, x, lam_g, lam_x, t, tol.scale_max)
    if (ss.sign_scaled <= tol.dual and ss.sign <= tol.dual_abs
            and ss.comp_scaled <= tol.complementarity and ss.comp <= tol.complementarity_abs):
        return "strong"
    G, H = nlp.comp_values(x)
    biactive = int(np.sum((G <= t) & (H <= t)))
    if biactive > M_SEARCH_MAX_BIACTIVE:
        return "undecided"
    ok, r = m_stationary(nlp, x, gx, grad, J, tol)
    if ok:
        return "M"
    reasons.append(f"not M-stationary for the MPCC (best residual {r:.2e} over the "
                   f"{3 ** biactive} cases of {biactive} biactive pair(s))")
    return "not"


def verify(nlp: NLP, x: np.ndarray | None, lam_g: np.ndarray | None = None,
           lam_x: np.ndarray | None = None, tol: Tolerances = DEFAULT_TOLERANCES,
           second_order: bool = True) -> Verification:
    """Check a point against the KKT conditions of ``nlp`` (the rule: module docstring) and,
    where they hold, the second-order test; never raises on bad solver output."""
    if x is None or np.asarray(x).shape != (nlp.n,) or not np.all(np.isfinite(x)):
        return _failed("no finite point of the right size")
    x = np.asarray(x, float)
    try:
        fx = nlp.f_raw(x)
        gx = nlp.g_raw(x)
        grad = nlp.grad_raw(x)
        J = nlp.jac_raw(x)
    except Exception as exc:  # an evaluation failure at the returned point is a failed check
        return _failed(f"evaluation failed: {exc}")
    if not (np.isfinite(fx) and np.all(np.isfinite(gx)) and np.all(np.isfinite(grad))):
        return _failed("non-finite f, g or gradient at the point", fx)
    inf_pr, inf_pr_s = _primal_measures(nlp, x, gx)
    mpcc = nlp.comp_residual(x)

    candidates: list[tuple[str, np.ndarray, np.ndarray, _Dual]] = []
    stat_ret = float("nan")
    returned = _returned_multipliers(nlp, lam_g, lam_x)
    if returned is not None:
        meas = _dual_measures(nlp, x, gx, grad, J, *returned, tol)
        stat_ret = meas.stat
        candidates.append(("returned", *returned, meas))
    primal_reasons = []
    if inf_pr_s > tol.primal:
        primal_reasons.append(f"primal infeasibility {inf_pr_s:.2e} > {tol.primal:g}")
    if inf_pr > tol.primal_abs:
        primal_reasons.append(f"absolute primal infeasibility {inf_pr:.2e} > {tol.primal_abs:g}")
    mpcc_reasons = ([f"MPCC residual {mpcc:.2e} > {tol.mpcc:g}"]
                    if nlp.meta.n_comp and not mpcc <= tol.mpcc else [])
    # a point that fails the primal or MPCC test fails whatever its multipliers: the exact fit
    # (TRF + LSMR: its cost grows with n times the LSMR iterations, > 120 s at n ~ 5 000) could
    # only lower the stationarity it reports, never change the verdict, so it is not tried
    primal_fails = bool(primal_reasons or mpcc_reasons)
    for exact in ((False,) if primal_fails else (False, True)):
        # the fast sparse fit, then (if it fails, at a primal-feasible point) the exact one
        if any(c[3].passes(tol) for c in candidates):
            break
        lg, lx = lsq_multipliers(nlp, x, gx, grad, J, tol, exact)
        candidates.append(("lsq", lg, lx, _dual_measures(nlp, x, gx, grad, J, lg, lx, tol)))
    # prefer the candidate that passes (the solver's own first); else the least failing one
    source, lg, lx, d = min(candidates, key=lambda c: (not c[3].passes(tol),
                                                       max(1.0, c[3].excess(tol))))
    reasons = list(primal_reasons)
    if d.stat_s > tol.dual:
        reasons.append(f"stationarity {d.stat_s:.2e} > {tol.dual:g}")
    if d.stat > tol.dual_abs:
        reasons.append(f"absolute stationarity {d.stat:.2e} > {tol.dual_abs:g}")
    if d.comp_s > tol.complementarity:
        reasons.append(f"complementarity {d.comp_s:.2e} > {tol.complementarity:g}")
    if d.comp > tol.complementarity_abs:
        reasons.append(f"absolute complementarity {d.comp:.2e} > {tol.complementarity_abs:g}")
    s_kind = ""
    if mpcc_reasons:
        reasons += mpcc_reasons
    elif nlp.meta.n_comp and not reasons:  # asked only of a first-order verified point
        s_kind = _mpcc_stationarity(nlp, x, gx, grad, J, lg, lx, tol, reasons)
    out = Verification(not reasons, "; ".join(reasons) or "ok", inf_pr, inf_pr_s, d.stat,
                       d.stat_s, source, d.comp, d.comp_s, mpcc, fx, lg, lx, stat_ret, s_kind)
    if not out.verified:
        out.second_order_reason = "not first-order verified"
    elif second_order:
        from robobench.second_order import second_order_test

        so = second_order_test(nlp, x, gx, J, lg, lx, tol)
        if so.verdict == "fail" and source == "returned":
            # the curvature depends on the multipliers: where other valid ones (the
            # least-squares fit) see no negative curvature, the multiplier is not unique and
            # the verdict is degenerate, not fail
            lg2, lx2 = lsq_multipliers(nlp, x, gx, grad, J, tol)
            if _dual_measures(nlp, x, gx, grad, J, lg2, lx2, tol).passes(tol):
                so2 = second_order_test(nlp, x, gx, J, lg2, lx2, tol)
                if so2.verdict != "fail":
                    so.verdict = "degenerate"
                    so.reason = (f"{so.reason} with the solver's multipliers, but not with "
                                 f"least-squares ones ({so2.verdict}): multipliers not unique")
        out.second_order, out.second_order_min_eig, out.second_order_reason = \
            so.verdict, so.min_eig, so.reason
    else:
        out.second_order_reason = "not requested"
    return out
