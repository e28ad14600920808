"""scipy.optimize's SLSQP and trust-constr on the NLP's exact, counted derivatives.

Why count here and not trust ``res.nfev``/``res.njev``: scipy's own counts have been inconsistent
across methods and releases (scipy #5566, #20281, #24767). Every callback below is one of the
NLP's counted evaluators, so the Result's counters are the evaluations scipy actually triggered.
The constraint value and Jacobian are memoised on the last point: SLSQP evaluates the equality
and inequality blocks through separate callbacks at the same x, and one g(x) serves both.

Multipliers, in robobench's convention ``L = f + lam_g' g + lam_x' x``:

- SLSQP (scipy >= 1.16) returns ``res.multipliers`` for its constraint rows, in Kraft's
  convention ``L = f - mu' c`` with ``c_eq = 0`` and ``c_ineq >= 0``. We pass equalities as
  ``g - lbg`` and inequalities as ``g - lbg >= 0`` (finite lower bounds) and ``ubg - g >= 0``
  (finite upper bounds), so ``lam_g = -mu`` on equality and lower rows, ``+mu`` on upper rows.
  SLSQP returns no bound multipliers: ``lam_x`` is None and the KKT check fits them.
- trust-constr returns ``res.v``, one array per constraint object, in the convention
  ``grad L = grad f + J' v`` (``lagrangian_grad``), which is robobench's; the bounds, passed as
  ``Bounds``, come last, and give ``lam_x``.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.optimize import Bounds, NonlinearConstraint, OptimizeResult, minimize

from robobench.nlp import NLP
from robobench.solvers.base import OptionSpec, Result, Solver, Status, Tracer

#: SLSQP exit modes (scipy/optimize/_slsqp_py.py) -> robobench status. Mode 4 ("inequality
#: constraints incompatible") is the linearised subproblem failing, which at degenerate points
#: (complementarity constraints) happens on feasible problems too: not an infeasibility claim.
SLSQP_STATUS: dict[int, Status] = {0: Status.CONVERGED, 9: Status.MAX_ITER}

#: trust-constr statuses -> robobench status; 2 (xtol: the step became tiny) is scipy's own
#: weaker success (res.success is True), hence acceptable; the KKT check decides the rest.
TRUST_CONSTR_STATUS: dict[int, Status] = {1: Status.CONVERGED, 2: Status.ACCEPTABLE,
                                          0: Status.MAX_ITER}


class _Memo:
    """g(x) and J(x) cached on the last x (exact equality), so repeated asks cost nothing."""

    def __init__(self, nlp: NLP):
        self.nlp = nlp
        self._xg: np.ndarray | None = None
        self._g = np.zeros(0)
        self._xj: np.ndarray | None = None
        self._j: sp.csr_matrix | None = None
        self._jd: np.ndarray | None = None

    def g(self, x: np.ndarray) -> np.ndarray:
        if self._xg is None or not np.array_equal(x, self._xg):
            self._g = self.nlp.g(x)
            self._xg = np.array(x, float)
        return self._g

    def jac(self, x: np.ndarray) -> sp.csr_matrix:
        if self._xj is None or not np.array_equal(x, self._xj):
            self._j = self.nlp.jac(x)
            self._jd = None
            self._xj = np.array(x, float)
        assert self._j is not None
        return self._j

    def jac_dense(self, x: np.ndarray) -> np.ndarray:
        J = self.jac(x)
        if self._jd is None:
            self._jd = J.toarray()
        return self._jd


class _TimeLimit:
    """Raises StopIteration from a scipy callback once the time budget is spent."""

    def __init__(self, budget: float):
        self.budget = budget
        self.t0 = time.perf_counter()
        self.hit = False

    def check(self) -> None:
        if time.perf_counter() - self.t0 > self.budget:
            self.hit = True
            raise StopIteration


class _ScipySolver(Solver):
    """Shared by the scipy.optimize adapters: versions, and no use for given multipliers."""

    accepts_duals: ClassVar[bool] = False

    @classmethod
    def versions(cls) -> tuple[str, str]:
        return scipy.__version__, f"scipy {scipy.__version__}"


class SLSQPSolver(_ScipySolver):
    """scipy's SLSQP (Kraft's SQP with BFGS Hessian) with exact gradients and dense Jacobians."""

    name: ClassVar[str] = "slsqp"
    description: ClassVar[str] = "scipy SLSQP (sequential least squares QP, BFGS Hessian)"
    #: SLSQP's ``ftol`` (Kraft's ``acc``) bounds the predicted change of f, not stationarity:
    #: at 1e-8 its points miss robobench's 1e-6 stationarity check on the IG problems (measured:
    #: 3/5 and 0/5 verified), at 1e-12 they pass (5/5, 5/5) for a few more iterations.
    options: ClassVar[dict[str, OptionSpec]] = {
        "tol": OptionSpec(float, 1e-12, "SLSQP's ftol (acc): bound on the change of f",
                          low=0.0, low_open=True),
    }

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        memo = _Memo(nlp)
        lbg, ubg = nlp.lbg, nlp.ubg
        eq = lbg == ubg
        low = np.isfinite(lbg) & ~eq
        upp = np.isfinite(ubg) & ~eq
        cons: list[dict[str, Any]] = []
        if eq.any():
            cons.append({"type": "eq", "fun": lambda x: memo.g(x)[eq] - lbg[eq],
                         "jac": lambda x: memo.jac_dense(x)[eq]})
        if low.any() or upp.any():
            cons.append({
                "type": "ineq",
                "fun": lambda x: np.concatenate([memo.g(x)[low] - lbg[low],
                                                 ubg[upp] - memo.g(x)[upp]]),
                "jac": lambda x: np.vstack([memo.jac_dense(x)[low], -memo.jac_dense(x)[upp]]),
            })
        bounds = Bounds(nlp.lbx, nlp.ubx) if np.isfinite(np.r_[nlp.lbx, nlp.ubx]).any() else None

        tracer = Tracer(nlp)
        iterates: list[np.ndarray] = []
        limit = _TimeLimit(opts["max_time"])

        def callback(intermediate_result: OptimizeResult) -> None:
            iterates.append(np.array(intermediate_result.x, float))
            tracer.add(len(iterates), intermediate_result.fun, math.nan, math.nan)
            limit.check()

        tracer.t0 = limit.t0 = w0 = time.perf_counter()
        c0 = time.process_time()
        try:
            res = minimize(nlp.f, x0, jac=nlp.grad, method="SLSQP", bounds=bounds,
                           constraints=cons, callback=callback,
                           options={"maxiter": opts["max_iter"], "ftol": opts["tol"],
                                    "disp": opts["verbose"],
                                    "iprint": 2 if opts["verbose"] else 0})
        except Exception as exc:  # an evaluator raised, or SLSQP rejected the input
            return Result(Status.ERROR, f"SLSQP failed: {type(exc).__name__}: {exc}", x0,
                          wall_time=time.perf_counter() - w0, cpu_time=time.process_time() - c0,
                          trace=tracer.rows)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0

        # trace: primal infeasibility of each iterate, computed after the timed solve
        for row, xk in zip(tracer.rows, iterates, strict=True):
            row["inf_pr"] = nlp.max_violation(xk)
        trace = [{"iteration": 0, "f": nlp.f_raw(x0), "inf_pr": nlp.max_violation(x0),
                  "inf_du": math.nan, "n_grad": 0, "time": 0.0}] + tracer.rows

        mode = int(res.status)
        status = Status.TIME_LIMIT if limit.hit else SLSQP_STATUS.get(mode, Status.ERROR)
        lam_g = None
        mult = getattr(res, "multipliers", None)
        neq, nlow, nupp = int(eq.sum()), int(low.sum()), int(upp.sum())
        if mult is not None and np.size(mult) == neq + nlow + nupp:
            mult = np.asarray(mult, float)
            lam_g = np.zeros(nlp.m)
            lam_g[eq] -= mult[:neq]
            lam_g[low] -= mult[neq:neq + nlow]
            lam_g[upp] += mult[neq + nlow:]
        elif nlp.m == 0:
            lam_g = np.zeros(0)
        return Result(status=status, message=f"{res.message} (exit mode {mode})",
                      x=np.asarray(res.x, float), lam_g=lam_g, lam_x=None, f=float(res.fun),
                      iterations=int(res.nit), wall_time=wall, cpu_time=cpu, trace=trace,
                      solver_specific={"exit_mode": mode, "scipy_nfev": int(res.nfev),
                                       "scipy_njev": int(res.njev),
                                       "time_limit_hit": limit.hit})


class TrustConstrSolver(_ScipySolver):
    """scipy's trust-constr (Byrd-Omojokun SQP / trust-region interior point), exact Hessians."""

    name: ClassVar[str] = "trust-constr"
    description: ClassVar[str] = "scipy trust-constr (trust-region SQP / interior point)"
    options: ClassVar[dict[str, OptionSpec]] = {
        "xtol": OptionSpec(float, 1e-10, "stop when the trust radius falls below this "
                           "(scipy's xtol; ends with status acceptable)", low=0.0,
                           low_open=True),
        "initial_barrier_parameter": OptionSpec(float, 0.1, "initial barrier parameter of the "
                                                "interior-point variant (scipy's default 0.1)",
                                                low=0.0, low_open=True),
    }

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        memo = _Memo(nlp)
        zeros = np.zeros(nlp.m)
        cons = []
        if nlp.m:
            # scipy asks for the constraints' part sum_i v_i H_i separately from the objective's
            # Hessian, hence sigma = 0 here (each is one counted Hessian evaluation)
            cons.append(NonlinearConstraint(memo.g, nlp.lbg, nlp.ubg, jac=memo.jac,
                                            hess=lambda x, v: nlp.hess_lag(x, v, sigma=0.0)))
        has_bounds = bool(np.isfinite(np.r_[nlp.lbx, nlp.ubx]).any())
        bounds = Bounds(nlp.lbx, nlp.ubx) if has_bounds else None

        tracer = Tracer(nlp)
        limit = _TimeLimit(opts["max_time"])

        def callback(intermediate_result: OptimizeResult) -> None:
            r = intermediate_result
            tracer.add(r.nit, r.fun, r.constr_violation, r.optimality,
                       tr_radius=r.tr_radius, barrier=getattr(r, "barrier_parameter", math.nan))
            limit.check()

        tracer.t0 = limit.t0 = w0 = time.perf_counter()
        c0 = time.process_time()
        try:
            res = minimize(nlp.f, x0, jac=nlp.grad, hess=lambda x: nlp.hess_lag(x, zeros),
                           method="trust-constr", bounds=bounds, constraints=cons,
                           callback=callback,
                           options={"maxiter": opts["max_iter"], "gtol": opts["tol"],
                                    "barrier_tol": opts["tol"], "xtol": opts["xtol"],
                                    "initial_barrier_parameter":
                                        opts["initial_barrier_parameter"],
                                    "verbose": 2 if opts["verbose"] else 0})
        except Exception as exc:
            return Result(Status.ERROR, f"trust-constr failed: {type(exc).__name__}: {exc}",
                          x0, wall_time=time.perf_counter() - w0,
                          cpu_time=time.process_time() - c0, trace=tracer.rows)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0

        code = int(res.status)
        status = Status.TIME_LIMIT if limit.hit else TRUST_CONSTR_STATUS.get(code, Status.ERROR)
        v = [np.asarray(a, float).reshape(-1) for a in res.v]
        lam_g = v[0] if nlp.m else np.zeros(0)
        lam_x = v[-1] if has_bounds else np.zeros(nlp.n)
        return Result(status=status, message=f"{res.message} (status {code}, {res.method})",
                      x=np.asarray(res.x, float), lam_g=lam_g, lam_x=lam_x, f=float(res.fun),
                      iterations=int(res.nit), cg_iterations=int(getattr(res, "cg_niter", 0)),
                      wall_time=wall, cpu_time=cpu, trace=tracer.rows,
                      solver_specific={"status_code": code, "method": str(res.method),
                                       "scipy_nfev": int(res.nfev), "scipy_njev": int(res.njev),
                                       "scipy_nhev": int(res.nhev),
                                       "time_limit_hit": limit.hit})
