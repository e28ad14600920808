"""Second-order test at a first-order verified point (called by kkt.verify).

A KKT point can be a minimum, a saddle or a maximum: -x^2 at 0 is stationary. The test looks at
the Hessian of the Lagrangian H = hess(f + lam_g' g) (bound multipliers add no curvature) with
the multipliers the first-order check accepted, reduced to the null space of the active
constraints (Nocedal & Wright, Thm 12.5/12.6; Gould's inertia theorem for the sparse form):

    S  strongly active: equality rows, fixed variables, and active inequalities and bounds whose
       multiplier exceeds ``tol.strongly_active * max(1, ||lam||_inf)``
    A  all active constraints (within ``tol.active``, as kkt.lsq_multipliers)
    e_S = min eig of Z_S' H Z_S (Z_S spans null(J_S)),  e_A the same on null(J_A)

Verdicts, with the curvature threshold c = CURVATURE_RTOL * max(1, max |H_ij|):

    pass        e_S > c: the critical cone lies in null(J_S), so the second-order sufficient
                condition holds (a strict local minimum)
    fail        e_A < -c (or e_S < -c with no weakly active constraint): a direction that keeps
                every active constraint active has negative curvature, so the point is no local
                minimum (a maximum or a saddle)
    degenerate  anything between: zero curvature (|e| <= c), weakly active constraints that
                the critical cone's sign conditions might rescue (a copositivity question this
                test does not answer), or a biactive complementarity pair, where the multiplier
                of the product row is not unique and the curvature depends on which one is used
    skipped     n above SECOND_ORDER_MAX_N (the reason says so), or the test could not finish

Small problems (free variables <= DENSE_MAX_N) use a dense null space (SVD) and eigvalsh. Larger
ones never form Z: the smallest eigenvalue of M = H + J_S' J_S / delta, which tends to e_S as
delta -> 0 (a quadratic penalty; Finsler's lemma), is found by shift-invert Lanczos (ARPACK
eigsh) with a shift sigma below Gershgorin's bound on H, each solve one sparse LU of the
quasi-definite [[H - sigma I, J'], [J, -delta I]].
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
#: curvature threshold relative to max(1, max |H_ij|)
CURVATURE_RTOL = 1e-6
#: penalty parameter of the sparse path, relative to max(1, max |H_ij|) / max(1, max |J_ij|)^2
PENALTY_DELTA = 1e-9


@dataclass
class SecondOrder:
    verdict: str      # pass, fail, degenerate, skipped
    min_eig: float    # e_S (nan when skipped; inf when the null space is {0})
    reason: str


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


def _min_eig_sparse(Hf: sp.spmatrix, Jr: sp.spmatrix, h_max: float) -> float:
    nf, r = Hf.shape[0], Jr.shape[0]
    j_max = float(abs(Jr).max()) if Jr.nnz else 1.0
    delta = PENALTY_DELTA * max(1.0, h_max) / max(1.0, j_max) ** 2
    Hc = Hf.tocsr()
    radius = np.asarray(abs(Hc).sum(axis=1)).ravel() - np.abs(Hc.diagonal())
    sigma = float(np.min(Hc.diagonal() - radius, initial=0.0)) - 1.0
    K = sp.bmat([[Hc - sigma * sp.identity(nf), Jr.T if r else None],
                 [Jr if r else None, -delta * sp.identity(r) if r else None]], format="csc")
    lu = spla.splu(K, permc_spec="COLAMD")
    pad = np.zeros(r)

    def solve(v: np.ndarray) -> np.ndarray:
        return lu.solve(np.concatenate([np.asarray(v, float).ravel(), pad]))[:nf]

    JtJ = (Jr.T @ Jr).tocsr() / delta if r else None

    def matvec(v: np.ndarray) -> np.ndarray:
        out = Hc @ v
        return out + JtJ @ v if JtJ is not None else out

    M = spla.LinearOperator((nf, nf), matvec=matvec, dtype=float)
    OPinv = spla.LinearOperator((nf, nf), matvec=solve, dtype=float)
    vals = spla.eigsh(M, k=1, sigma=sigma, which="LM", OPinv=OPinv, tol=1e-10,
                      maxiter=5000, return_eigenvectors=False)
    return float(vals[0])


def _reduced_min_eig(H: sp.csr_matrix, J: sp.csr_matrix, rows: np.ndarray, fixed: np.ndarray,
                     h_max: float, dense_max: int) -> float:
    """Smallest eigenvalue of H on {d : J[rows] d = 0, d[fixed] = 0} (inf if that is {0})."""
    free = np.flatnonzero(~fixed)
    if free.size == 0:
        return float("inf")
    Hf = H[free][:, free]
    Jr = J[np.flatnonzero(rows)][:, free] if J.shape[0] else sp.csr_matrix((0, free.size))
    Jr = Jr[np.flatnonzero(np.diff(Jr.tocsr().indptr))] if Jr.shape[0] else Jr  # zero rows
    if free.size <= dense_max:
        return _min_eig_dense(Hf, Jr)
    return _min_eig_sparse(Hf, Jr, h_max)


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
        e_s = _reduced_min_eig(H, J, row_strong, x_strong, h_max, dense_max)
        e_a = (_reduced_min_eig(H, J, row_act, x_act, h_max, dense_max) if weak else e_s)
    except (spla.ArpackNoConvergence, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        return SecondOrder("skipped", nan, f"eigenvalue computation did not finish: "
                           f"{type(exc).__name__}: {exc}"[:300])
    biactive = _biactive_pairs(nlp, x, tol)
    if e_s > c:
        return SecondOrder("pass", e_s, f"reduced Hessian positive definite (min eig "
                           f"{e_s:.3g} > {c:.1g})")
    if e_a < -c:
        if biactive:
            return SecondOrder("degenerate", e_s, f"negative curvature {e_a:.3g} at "
                               f"{biactive} biactive complementarity pair(s), where the "
                               "product row's multiplier is not unique")
        return SecondOrder("fail", e_s, f"negative curvature {e_a:.3g} < -{c:.1g} on the "
                           "null space of the active constraints: not a local minimum")
    if weak:
        return SecondOrder("degenerate", e_s, f"min eig {e_s:.3g} on the strongly active "
                           f"null space with {weak} weakly active constraint(s): the critical "
                           "cone is not a subspace")
    return SecondOrder("degenerate", e_s, f"singular reduced Hessian (min eig {e_s:.3g}, "
                       f"|.| <= {c:.1g})")
