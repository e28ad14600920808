"""Second-order test at a first-order verified point (called by kkt.verify).

A KKT point can be a minimum, a saddle or a maximum: -x^2 at 0 is stationary. The test looks at
the Hessian of the Lagrangian H = hess(f + lam_g' g) (bound multipliers add no curvature) with
the multipliers the first-order check accepted, reduced to the null space of the active
constraints (Nocedal & Wright, Thm 12.5/12.6; Gould's inertia theorem for the sparse form):

    S  strongly active: equality rows, fixed variables, and active inequalities and bounds whose
       multiplier exceeds ``tol.strongly_active * max(1, ||lam||_inf)``
    A  all active constraints (within ``tol.active``, as kkt.lsq_multipliers)
    e_S = min eig of Z_S' H Z_S (Z_S spans null(J_S)),  e_A the same on null(J_A)

Verdicts, with the curvature thresholds c = CURVATURE_RTOL * max(1, max |H_ij|) and
c_fail = CURVATURE_FAIL_RTOL * max(1, max |H_ij|) (1e-6 and 1e-4):

    pass        e_S > c: the critical cone lies in null(J_S), so the second-order sufficient
                condition holds (a strict local minimum)
    fail        e_A < -c_fail (or e_S, with no weakly active constraint): a direction that keeps
                every active constraint active has negative curvature, so the point is no local
                minimum (a maximum or a saddle)
    degenerate  anything between: curvature in [-c_fail, c], weakly active constraints that
                the critical cone's sign conditions might rescue (a copositivity question this
                test does not answer), or a biactive complementarity pair, where the multiplier
                of the product row is not unique and the curvature depends on which one is used
    skipped     n above SECOND_ORDER_MAX_N (the reason says so), or the test could not finish

Small problems (free variables <= DENSE_MAX_N) use a dense null space (SVD) and eigvalsh. Larger
ones never form Z. The verdict comes from inertia: by Gould's theorem the KKT matrix
[[H - s I, J'], [J, -delta I]] has as many negative eigenvalues as J has rows plus the reduced
eigenvalues below s, counted by Sylvester's law from the pivots of one sparse LU with symmetric
(diagonal) pivoting, at s = -c_fail and s = +c. The value itself, the smallest eigenvalue of
H + J' J / delta (which tends to e_S as delta -> 0), is found by shift-invert Lanczos (ARPACK
eigsh) up to LANCZOS_MAX_N free variables when the counts say "positive definite" (first from a
Gershgorin shift with LANCZOS_FIRST_ITER restarts, then from 0) or could not be made; otherwise,
and above LANCZOS_MAX_N, second_order_min_eig is NaN and the reason gives the counts (the
verdict is the counts' in every case where they exist, so it does not depend on whether the
value was computed). At n = 10 000 Lanczos took 2-3 minutes without converging
(bench-verify), the two factorizations a fraction of a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from robobench.kkt import Tolerances, active_sets
from robobench.nlp import NLP

#: above this many variables the test is skipped (and says so): measured by bench-verify
SECOND_ORDER_MAX_N = 50_000
#: at most this many free variables use the dense null-space path
DENSE_MAX_N = 400
#: curvature thresholds relative to max(1, max |H_ij|): above +CURVATURE_RTOL passes, below
#: -CURVATURE_FAIL_RTOL fails. Wider on the negative side: the reduced curvature of a
#: collocation problem shrinks with its step (cartpole-swingup: min eig 1e-4 at N = 25, 8e-6
#: at N = 100), and Ipopt's converged N = 1 000 point shows two eigenvalues in (-2e-4, -2e-6)
#: that are the approximate multipliers' noise rather than a saddle
CURVATURE_RTOL = 1e-6
CURVATURE_FAIL_RTOL = 1e-4
#: penalty parameter of the sparse path, relative to max(1, max |H_ij|) / max(1, max |J_ij|)^2
PENALTY_DELTA = 1e-9
#: the sparse path computes the eigenvalue itself (Lanczos) up to this many free variables;
#: above, the verdict comes from inertia alone and second_order_min_eig is NaN
LANCZOS_MAX_N = 2_000
LANCZOS_MAX_ITER = 300
#: restarts allowed from the Gershgorin shift before the shift 0 is tried (positive definite
#: points only, see _curvature_sparse)
LANCZOS_FIRST_ITER = 20


@dataclass
class SecondOrder:
    verdict: str      # pass, fail, degenerate, skipped
    min_eig: float    # e_S (nan when skipped or not computed; inf when the null space is {0})
    reason: str


@dataclass
class _Curvature:
    """What is known of the smallest reduced eigenvalue e: its value (nan if not computed) and
    whether e < -c_fail and e < c (from the value, or from inertia counts)."""

    value: float
    below_minus_c: bool
    below_plus_c: bool
    how: str


def _from_value(e: float, c_lo: float, c_hi: float, how: str) -> _Curvature:
    return _Curvature(e, e < -c_lo, e < c_hi, how)


def _min_eig_dense(Hf: sp.spmatrix, Jr: sp.spmatrix) -> float:
    nf = Hf.shape[0]
    if Jr.shape[0]:
        Z = sla.null_space(Jr.toarray(), rcond=1e-10)
    else:
        Z = np.eye(nf)
    if Z.shape[1] == 0:
        return float("inf")
    R = Z.T @ (Hf @ Z)
    return float(sla.eigvalsh((R + R.T) / 2, subset_by_index=[0, 0])[0])


def _kkt(Hc: sp.csr_matrix, Jr: sp.csr_matrix, shift: float, delta: float) -> sp.csc_matrix:
    nf, r = Hc.shape[0], Jr.shape[0]
    return sp.bmat([[Hc - shift * sp.identity(nf), Jr.T if r else None],
                    [Jr if r else None, -delta * sp.identity(r) if r else None]], format="csc")


def _negative_pivots(K: sp.csc_matrix) -> int | None:
    """Negative eigenvalues of the symmetric K by Sylvester's law of inertia: a sparse LU with
    symmetric (diagonal) pivoting is K = P'(L D L')P, and D = diag(U). None if SuperLU had to
    pivot off the diagonal (then the count would not be the inertia)."""
    lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    d = lu.U.diagonal()
    if not np.array_equal(lu.perm_r, lu.perm_c) or not np.all(np.isfinite(d)) or \
            np.any(d == 0):
        return None
    return int(np.sum(d < 0))


def _min_eig_lanczos(Hc: sp.csr_matrix, Jr: sp.csr_matrix, delta: float,
                     floor: float | None = None, maxiter: int = LANCZOS_MAX_ITER) -> float:
    """Smallest eigenvalue of H + J'J/delta (-> e as delta -> 0) by shift-invert Lanczos.

    ``floor``: a number known to lie below every eigenvalue (from the inertia counts), used as
    the shift; without it the shift is a Gershgorin bound of H minus 1, far below the smallest
    eigenvalue on the trajectory problems, where ARPACK sometimes needed its 300 restarts (2 s
    at arm-two-walls:N=20) and still did not converge."""
    nf, r = Hc.shape[0], Jr.shape[0]
    if floor is None:
        radius = np.asarray(abs(Hc).sum(axis=1)).ravel() - np.abs(Hc.diagonal())
        sigma = float(np.min(Hc.diagonal() - radius, initial=0.0)) - 1.0
    else:
        sigma = floor
    lu = spla.splu(_kkt(Hc, Jr, sigma, delta), permc_spec="COLAMD")
    pad = np.zeros(r)
    JtJ = (Jr.T @ Jr).tocsr() / delta if r else None

    def matvec(v: np.ndarray) -> np.ndarray:
        out = Hc @ v
        return out + JtJ @ v if JtJ is not None else out

    M = spla.LinearOperator((nf, nf), matvec=matvec, dtype=float)
    OPinv = spla.LinearOperator((nf, nf), dtype=float, matvec=lambda v: lu.solve(
        np.concatenate([np.asarray(v, float).ravel(), pad]))[:nf])
    vals = spla.eigsh(M, k=1, sigma=sigma, which="LM", OPinv=OPinv, tol=1e-8,
                      maxiter=maxiter, return_eigenvectors=False)
    return float(vals[0])


def _curvature_sparse(Hf: sp.spmatrix, Jr: sp.spmatrix, h_max: float, c_lo: float,
                      c_hi: float) -> _Curvature:
    """Inertia of [[H -+ c I, J'], [J, -delta I]] (Gould: negative eigenvalues = rows of J +
    reduced eigenvalues below +-c), plus the value by Lanczos up to LANCZOS_MAX_N."""
    nf, r = Hf.shape[0], Jr.shape[0]
    j_max = float(abs(Jr).max()) if Jr.nnz else 1.0
    delta = PENALTY_DELTA * max(1.0, h_max) / max(1.0, j_max) ** 2
    Hc = Hf.tocsr()
    lo = _negative_pivots(_kkt(Hc, Jr, -c_lo, delta))
    hi = _negative_pivots(_kkt(Hc, Jr, c_hi, delta))
    value = float("nan")
    counted = lo is not None and hi is not None
    # the value is only informative once the counts are known; Lanczos is cheap when the
    # reduced Hessian is positive definite and slow (0.8 s at arm-two-walls:N=20, against
    # 25 ms for the whole verification without it) when the penalised matrix has the large
    # negative eigenvalues of a degenerate point, where the counts already give the verdict
    if nf <= LANCZOS_MAX_N and (not counted or hi - r == 0):
        try:
            if counted:
                # positive definite by the counts. ARPACK's speed is not monotone in the shift:
                # the Gershgorin shift is fastest where it converges at all (arm-reach:N=20:
                # 8 ms, against 36 ms from 0), but fails on others (al's arm-two-walls:N=20
                # point: 300 restarts, 1.9 s); 0, below every eigenvalue of H + J'J/delta by
                # the counts, converged on all the stored points (0.025 s there)
                try:
                    value = _min_eig_lanczos(Hc, Jr, delta, None, LANCZOS_FIRST_ITER)
                except spla.ArpackNoConvergence:
                    value = _min_eig_lanczos(Hc, Jr, delta, 0.0)
            else:
                value = _min_eig_lanczos(Hc, Jr, delta, None)
        except spla.ArpackNoConvergence:
            pass
    if not counted:
        if np.isnan(value):
            raise RuntimeError("no symmetric factorization for the inertia, and Lanczos did "
                               "not converge")
        return _from_value(value, c_lo, c_hi, "Lanczos")
    return _Curvature(value, lo - r > 0, hi - r > 0, f"inertia: {lo - r} reduced "
                      f"eigenvalue(s) < -{c_lo:.1g}, {hi - r} < {c_hi:.1g}")


def _reduced_curvature(H: sp.csr_matrix, J: sp.csr_matrix, rows: np.ndarray,
                       fixed: np.ndarray, h_max: float, c_lo: float, c_hi: float,
                       dense_max: int) -> _Curvature:
    """The smallest eigenvalue of H on {d : J[rows] d = 0, d[fixed] = 0} (inf if that is {0})."""
    free = np.flatnonzero(~fixed)
    if free.size == 0:
        return _from_value(float("inf"), c_lo, c_hi, "empty null space")
    Hf = H[free][:, free]
    Jr = J[np.flatnonzero(rows)][:, free] if J.shape[0] else sp.csr_matrix((0, free.size))
    Jr = Jr[np.flatnonzero(np.diff(Jr.tocsr().indptr))] if Jr.shape[0] else Jr  # zero rows
    if free.size <= dense_max:
        return _from_value(_min_eig_dense(Hf, Jr), c_lo, c_hi, "dense")
    return _curvature_sparse(Hf, Jr, h_max, c_lo, c_hi)


def _biactive_pairs(nlp: NLP, x: np.ndarray, tol: Tolerances) -> int:
    if not nlp.meta.n_comp:
        return 0
    G, H = nlp.comp_values(x)
    t = max(tol.mpcc, tol.active)
    return int(np.sum((np.abs(G) <= t) & (np.abs(H) <= t)))


def second_order_test(nlp: NLP, x: np.ndarray, gx: np.ndarray, J: sp.csr_matrix,
                      lam_g: np.ndarray, lam_x: np.ndarray, tol: Tolerances,
                      max_n: int = SECOND_ORDER_MAX_N, dense_max: int = DENSE_MAX_N
                      ) -> SecondOrder:
    """The verdict at a first-order verified point (module docstring)."""
    nan = float("nan")
    if nlp.n > max_n:
        return SecondOrder("skipped", nan, f"n = {nlp.n} above the second-order size cap "
                           f"{max_n}")
    try:
        H = nlp.hess_lag_raw(x, lam_g).tocsr()
    except Exception as exc:  # an evaluation failure is no verdict on the point
        return SecondOrder("skipped", nan, f"Hessian evaluation failed: {exc}")
    if H.nnz and not np.all(np.isfinite(H.data)):
        return SecondOrder("skipped", nan, "non-finite Hessian of the Lagrangian")
    h_max = float(abs(H).max()) if H.nnz else 0.0
    c = CURVATURE_RTOL * max(1.0, h_max)
    c_fail = CURVATURE_FAIL_RTOL * max(1.0, h_max)
    thr = tol.strongly_active * max(1.0, float(np.max(np.abs(lam_g), initial=0.0)),
                                    float(np.max(np.abs(lam_x), initial=0.0)))
    eq = nlp.lbg == nlp.ubg
    glo, ghi = active_sets(gx, nlp.lbg, nlp.ubg, tol.active)
    xlo, xhi = active_sets(x, nlp.lbx, nlp.ubx, tol.active)
    row_act = eq | glo | ghi
    row_strong = eq | ((glo | ghi) & (np.abs(lam_g) > thr))
    x_act = (nlp.lbx == nlp.ubx) | xlo | xhi
    x_strong = (nlp.lbx == nlp.ubx) | ((xlo | xhi) & (np.abs(lam_x) > thr))
    weak = int(np.sum(row_act & ~row_strong) + np.sum(x_act & ~x_strong))
    try:
        cs = _reduced_curvature(H, J, row_strong, x_strong, h_max, c_fail, c, dense_max)
        ca = (_reduced_curvature(H, J, row_act, x_act, h_max, c_fail, c, dense_max)
              if weak else cs)
    except (spla.ArpackNoConvergence, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        return SecondOrder("skipped", nan, f"eigenvalue computation did not finish: "
                           f"{type(exc).__name__}: {exc}"[:300])
    e_s = cs.value
    shown = f"{e_s:.3g}" if np.isfinite(e_s) or np.isinf(e_s) else f"not computed ({cs.how})"
    biactive = _biactive_pairs(nlp, x, tol)
    if not cs.below_plus_c:
        return SecondOrder("pass", e_s, f"reduced Hessian positive definite (min eig {shown} "
                           f"> {c:.1g})")
    if ca.below_minus_c:
        neg = f"{ca.value:.3g}" if np.isfinite(ca.value) else f"({ca.how})"
        if biactive:
            return SecondOrder("degenerate", e_s, f"negative curvature {neg} at {biactive} "
                               "biactive complementarity pair(s), where the product row's "
                               "multiplier is not unique")
        return SecondOrder("fail", e_s, f"negative curvature {neg} < -{c_fail:.1g} on the null "
                           "space of the active constraints: not a local minimum")
    if weak:
        return SecondOrder("degenerate", e_s, f"min eig {shown} on the strongly active null "
                           f"space with {weak} weakly active constraint(s): the critical cone "
                           "is not a subspace")
    return SecondOrder("degenerate", e_s, f"singular reduced Hessian (min eig {shown}, "
                       f"|.| <= {c:.1g})")
