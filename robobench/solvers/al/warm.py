"""Warm starts: the initial multiplier estimate of the outer loop.

- ``primal``: the given x, ``lam = 0``.
- ``primal-dual``: the given x and multipliers ``lam_g0`` (robobench's sign, L = f + lam_g'g),
  converted to the AL's sign: ``lam = -lam_g0``. ``lam_x0`` is not needed: bounds on x are kept
  by the inner solver's projection and carry no multiplier in L_A.
- ``lsq``: the given x and ``lam_g`` from a sign-constrained least-squares fit of stationarity
  ``grad f + J' lam_g + lam_x = 0`` over the constraints and bounds active at x (equalities
  free, active upper bounds >= 0, active lower bounds <= 0, inactive ones 0), solved by
  ``scipy.optimize.lsq_linear``. Its grad f and J are the first inner iteration's, so the fit
  costs no extra counted evaluation.
- ``auto`` (default): ``primal-dual`` when ``lam_g0`` is given, else ``primal``.

A warm start often also wants a larger initial penalty (the multipliers are already good, so
the penalty need not be small to keep early iterations from being dragged to infeasible
points): that is the solver option ``mu0``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import lsq_linear

from robobench.solvers.al.model import ALModel

WARM_MODES = ("auto", "primal", "primal-dual", "lsq")

#: scaled distance within which a constraint or bound counts as active for the ``lsq`` fit
ACTIVE_TOL = 1e-5


def initial_multipliers(model: ALModel, x0: np.ndarray, lam_g0: np.ndarray | None,
                        mode: str) -> tuple[np.ndarray, str]:
    """(lam in the AL's sign, the mode actually used)."""
    m = model.m
    if mode == "auto":
        mode = "primal-dual" if lam_g0 is not None else "primal"
    if mode == "primal-dual":
        if lam_g0 is None:
            return np.zeros(m), "primal (no lam_g0 given)"
        lg = np.asarray(lam_g0, float).reshape(-1)
        if lg.shape != (m,) or not np.all(np.isfinite(lg)):
            return np.zeros(m), "primal (lam_g0 unusable)"
        return model.model_multipliers(lg), "primal-dual"
    if mode == "lsq":
        return -lsq_multipliers(model, x0), "lsq"
    return np.zeros(m), "primal"


def lsq_multipliers(model: ALModel, x: np.ndarray) -> np.ndarray:
    """Sign-constrained least-squares lam_g (robobench's sign) at x."""
    n, m = model.n, model.m
    if m == 0:
        return np.zeros(0)
    gf, J, c = model.derivatives(x)
    lbg, ubg, lbx, ubx = model.lbg, model.ubg, model.lbx, model.ubx

    def near(v: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.isfinite(b) & (np.abs(v - b) <= ACTIVE_TOL * np.maximum(1.0, np.abs(b)))

    eq = lbg == ubg
    glo, ghi = near(c, lbg) & ~eq, near(c, ubg) & ~eq
    xlo, xhi = near(x, lbx), near(x, ubx)
    grow = np.flatnonzero(eq | glo | ghi)
    xrow = np.flatnonzero(xlo | xhi)
    if grow.size == 0:
        return np.zeros(m)
    lo = np.concatenate([np.where(ghi[grow] & ~glo[grow], 0.0, -np.inf),
                         np.where(xhi[xrow] & ~xlo[xrow], 0.0, -np.inf)])
    hi = np.concatenate([np.where(glo[grow] & ~ghi[grow], 0.0, np.inf),
                         np.where(xlo[xrow] & ~xhi[xrow], 0.0, np.inf)])
    Jd = J.toarray() if sp.issparse(J) else J
    k = grow.size + xrow.size
    if n * k <= 4_000_000:
        A = np.hstack([Jd[grow].T, np.eye(n)[:, xrow]])
        sol = lsq_linear(A, -gf, bounds=(lo, hi), method="bvls" if k <= 200 else "trf",
                         tol=1e-12, max_iter=1000)
    else:
        E = sp.csr_matrix((np.ones(xrow.size), (xrow, np.arange(xrow.size))),
                          shape=(n, xrow.size))
        A = sp.hstack([sp.csr_matrix(J)[grow].T, E]).tocsr()
        sol = lsq_linear(A, -gf, bounds=(lo, hi), lsq_solver="lsmr", tol=1e-10,
                         max_iter=2000)
    lam_g = np.zeros(m)
    lam_g[grow] = sol.x[: grow.size]
    return lam_g
