"""IPOPT through cyipopt's low-level ``cyipopt.Problem`` interface.

Why the low-level interface and not ``cyipopt.minimize_ipopt``: the scipy-style wrapper memoises
through private scipy helpers (cyipopt #161), hides the intermediate callback and the bound
multipliers, and cannot pass the exact sparse Hessian by coordinates. Here every callback is one
of the NLP's counted evaluators, so the counters in the Result are exactly the evaluations Ipopt
asked for (``counting = "nlp-counters"``).

Sign conventions. Ipopt's Lagrangian is ``f + lambda' g - z_L' x + z_U' x`` with ``z_L, z_U >= 0``,
so ``lam_g = lambda`` (same sign as robobench's) and ``lam_x = z_U - z_L``; checked by the tests
(stationarity on hs071 and on rosenbrock-box, whose solution sits on an upper bound).

This module also holds the Ipopt knowledge the CasADi ``ipopt`` plugin adapter shares (return
status names, warm-start options), so both adapters treat Ipopt the same way.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np

from robobench.kkt import stationarity_residual
from robobench.nlp import NLP
from robobench.solvers.base import OptionSpec, Result, Solver, Status, Tracer

#: what Ipopt treats as an infinite bound is |b| >= nlp_upper_bound_inf = 1e19; use twice that
IPOPT_INF = 2e19

#: Ipopt's ApplicationReturnStatus codes (IpReturnCodes_inc.h) -> (name, robobench status)
IPOPT_STATUS: dict[int, tuple[str, Status]] = {
    0: ("Solve_Succeeded", Status.CONVERGED),
    1: ("Solved_To_Acceptable_Level", Status.ACCEPTABLE),
    2: ("Infeasible_Problem_Detected", Status.INFEASIBLE),
    3: ("Search_Direction_Becomes_Too_Small", Status.ERROR),
    4: ("Diverging_Iterates", Status.ERROR),
    5: ("User_Requested_Stop", Status.ERROR),
    6: ("Feasible_Point_Found", Status.ERROR),
    -1: ("Maximum_Iterations_Exceeded", Status.MAX_ITER),
    -2: ("Restoration_Failed", Status.ERROR),
    -3: ("Error_In_Step_Computation", Status.ERROR),
    -4: ("Maximum_CpuTime_Exceeded", Status.TIME_LIMIT),
    -5: ("Maximum_WallTime_Exceeded", Status.TIME_LIMIT),
    -10: ("Not_Enough_Degrees_Of_Freedom", Status.ERROR),
    -11: ("Invalid_Problem_Definition", Status.ERROR),
    -12: ("Invalid_Option", Status.ERROR),
    -13: ("Invalid_Number_Detected", Status.ERROR),
    -100: ("Unrecoverable_Exception", Status.ERROR),
    -101: ("NonIpopt_Exception_Thrown", Status.ERROR),
    -102: ("Insufficient_Memory", Status.ERROR),
    -199: ("Internal_Error", Status.ERROR),
}

#: the same statuses by name (CasADi reports Ipopt's status as this string)
IPOPT_STATUS_BY_NAME: dict[str, Status] = {name: st for name, st in IPOPT_STATUS.values()}

WARM_CHOICES = ("auto", "none", "primal", "primal-dual")
WARM_DOC = ("warm start: 'none' (the solver's own initialisation around x0), 'primal' (keep x0 "
            "close: bound pushes 1e-9, mu_init 1e-6), 'primal-dual' (also the given multipliers), "
            "'auto' = 'primal-dual' when multipliers are given, else 'none'")

#: pushes for warm starts: a start on an active bound stays within 1e-9 of it instead of being
#: moved 1e-2 into the interior, which would undo most of what the warm start brings
WARM_PUSH = 1e-9
#: barrier parameter for warm starts: a (near-)solution is already close to the central path end
WARM_MU = 1e-6

LINEAR_SOLVERS = ("default", "mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso", "spral")


def resolve_warm(warm: str, lam_g0: np.ndarray | None, lam_x0: np.ndarray | None) -> str:
    """The effective warm-start mode ('none' | 'primal' | 'primal-dual') for an 'auto' option."""
    if warm == "auto":
        return "primal-dual" if lam_g0 is not None or lam_x0 is not None else "none"
    return warm


def ipopt_warm_options(mode: str, mu_init: float) -> dict[str, Any]:
    """Ipopt options for a warm-start mode; ``mu_init > 0`` (user's) always wins."""
    opts: dict[str, Any] = {}
    if mode in ("primal", "primal-dual"):
        opts.update({"bound_push": WARM_PUSH, "bound_frac": WARM_PUSH,
                     "slack_bound_push": WARM_PUSH, "slack_bound_frac": WARM_PUSH,
                     "mu_init": WARM_MU})
    if mode == "primal-dual":
        opts.update({"warm_start_init_point": "yes",
                     "warm_start_bound_push": WARM_PUSH, "warm_start_bound_frac": WARM_PUSH,
                     "warm_start_slack_bound_push": WARM_PUSH,
                     "warm_start_slack_bound_frac": WARM_PUSH,
                     "warm_start_mult_bound_push": WARM_PUSH})
    if mu_init > 0:
        opts["mu_init"] = mu_init
    return opts


def split_bound_multipliers(lam_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """robobench lam_x -> Ipopt's (z_L, z_U), both >= 0, with lam_x = z_U - z_L."""
    return np.maximum(-lam_x, 0.0), np.maximum(lam_x, 0.0)


def finite_or_big(v: np.ndarray, big: float = IPOPT_INF) -> np.ndarray:
    """Infinite bounds as +-big (Ipopt's convention for 'no bound')."""
    return np.where(np.isfinite(v), v, np.sign(v) * big)


def recover_fixed_multipliers(nlp: NLP, x: np.ndarray, lam_g: np.ndarray,
                              lam_x: np.ndarray) -> tuple[np.ndarray, int]:
    """Fill the multipliers of fixed variables (lbx == ubx) that Ipopt 3.11 leaves at zero.

    Ipopt's default ``fixed_variable_treatment = make_parameter`` removes fixed variables from
    the problem, and before 3.14 reports zero bound multipliers for them. Their stationarity row
    is free (a fixed variable's multiplier has no sign), so it is exactly
    ``lam_x[j] = -(grad f + J' lam_g)[j]``. Uses uncounted evaluators; returns (lam_x, count).
    """
    fixed = (nlp.lbx == nlp.ubx) & (lam_x == 0.0)
    if not fixed.any():
        return lam_x, 0
    r = stationarity_residual(nlp, x, lam_g, None)
    out = lam_x.copy()
    out[fixed] = -r[fixed]
    return out, int(fixed.sum())


def _cyipopt() -> Any:
    import cyipopt  # optional backend: imported on use, so listing solvers never needs it

    return cyipopt


class _Callbacks:
    """The object cyipopt calls: each method forwards to one counted NLP evaluator.

    ``intermediate`` records a trace row per Ipopt iteration. Ipopt documents the values it
    passes: inf_pr is the unscaled constraint violation, inf_du the scaled dual infeasibility.
    It also stops the solve (returns False: User_Requested_Stop, with the current iterate) once
    the wall clock passes ``deadline``: Ipopt 3.11 (Debian's) has only ``max_cpu_time``, and on
    a loaded machine CPU time lags the wall clock, so the harness killed such runs at their
    wall-clock limit with no point stored.
    """

    def __init__(self, nlp: NLP, tracer: Tracer):
        self.nlp = nlp
        self.tracer = tracer
        self.last_iter = 0
        #: perf_counter time after which ``intermediate`` stops the solve (set at its start)
        self.deadline = math.inf
        self.out_of_time = False
        self._struct_j = (nlp.jac_rows.astype(np.int64), nlp.jac_cols.astype(np.int64))
        self._struct_h = (nlp.hess_rows.astype(np.int64), nlp.hess_cols.astype(np.int64))

    def objective(self, x: np.ndarray) -> float:
        return self.nlp.f(x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.nlp.grad(x)

    def constraints(self, x: np.ndarray) -> np.ndarray:
        return self.nlp.g(x)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.nlp.jac_values(x)

    def jacobianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self._struct_j

    def hessianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self._struct_h  # lower triangle (row >= col), as Ipopt wants

    def hessian(self, x: np.ndarray, lagrange: np.ndarray, obj_factor: float) -> np.ndarray:
        return self.nlp.hess_values(x, lagrange, obj_factor)

    def intermediate(self, alg_mod: int, iter_count: int, obj_value: float, inf_pr: float,
                     inf_du: float, mu: float, d_norm: float, regularization_size: float,
                     alpha_du: float, alpha_pr: float, ls_trials: int) -> bool:
        self.last_iter = int(iter_count)
        self.tracer.add(iter_count, obj_value, inf_pr, inf_du, mu=mu, alg_mod=alg_mod,
                        alpha_pr=alpha_pr)
        if time.perf_counter() > self.deadline:
            self.out_of_time = True
            return False
        return True


class IpoptSolver(Solver):
    """Ipopt (interior point, exact Hessian) via cyipopt, on the NLP's counted evaluators."""

    name: ClassVar[str] = "ipopt"
    description: ClassVar[str] = "Ipopt interior-point method through cyipopt (exact Hessian)"
    accepts_duals: ClassVar[bool] = True
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_DOC, WARM_CHOICES),
        "mu_init": OptionSpec(float, 0.0, "initial barrier parameter; 0 = Ipopt's 0.1, or 1e-6 "
                              "for warm starts"),
        "linear_solver": OptionSpec(str, "default", "Ipopt's linear_solver ('default' = Ipopt's "
                                    "own choice, MUMPS in Debian's build)", LINEAR_SOLVERS),
        "hessian": OptionSpec(str, "exact", "Ipopt's hessian_approximation",
                              ("exact", "limited-memory")),
    }

    @classmethod
    def available(cls) -> tuple[bool, str]:
        try:
            _cyipopt()
        except Exception as exc:  # ImportError, or a broken libipopt behind it
            return False, f"cyipopt is not importable: {exc}"
        return True, ""

    @classmethod
    def versions(cls) -> tuple[str, str]:
        try:
            cy = _cyipopt()
        except Exception:
            return "", ""
        ver = ".".join(str(v) for v in getattr(cy, "IPOPT_VERSION", ()))
        return ver, f"cyipopt {getattr(cy, '__version__', '?')}"

    @staticmethod
    def _time_option() -> str:
        """Ipopt 3.11 has only max_cpu_time; max_wall_time arrived in 3.14."""
        ver = tuple(getattr(_cyipopt(), "IPOPT_VERSION", (0, 0, 0)))
        return "max_wall_time" if ver >= (3, 14) else "max_cpu_time"

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        ok, why = self.available()
        if not ok:
            return Result(Status.ERROR, why, x0)
        cy = _cyipopt()
        warm = resolve_warm(opts["warm"], lam_g0, lam_x0)
        ipopt_opts: dict[str, Any] = {
            "tol": opts["tol"], "max_iter": opts["max_iter"],
            self._time_option(): opts["max_time"],
            "print_level": 5 if opts["verbose"] else 0,
            "hessian_approximation": opts["hessian"],
        }
        if not opts["verbose"]:
            ipopt_opts["sb"] = "yes"  # no banner
        if opts["linear_solver"] != "default":
            ipopt_opts["linear_solver"] = opts["linear_solver"]
        ipopt_opts.update(ipopt_warm_options(warm, opts["mu_init"]))
        lagrange: Any = []
        zl: Any = []
        zu: Any = []
        if warm == "primal-dual":
            lg = np.zeros(nlp.m) if lam_g0 is None else np.asarray(lam_g0, float).reshape(-1)
            lx = np.zeros(nlp.n) if lam_x0 is None else np.asarray(lam_x0, float).reshape(-1)
            if lg.shape != (nlp.m,) or lx.shape != (nlp.n,):
                return Result(Status.ERROR, f"warm start multipliers have sizes {lg.size}, "
                              f"{lx.size}; expected {nlp.m}, {nlp.n}", x0)
            lagrange = lg
            zl, zu = split_bound_multipliers(lx)

        tracer = Tracer(nlp)
        cb = _Callbacks(nlp, tracer)
        try:
            problem = cy.Problem(n=nlp.n, m=nlp.m, problem_obj=cb,
                                 lb=finite_or_big(nlp.lbx), ub=finite_or_big(nlp.ubx),
                                 cl=finite_or_big(nlp.lbg), cu=finite_or_big(nlp.ubg))
            for k, v in ipopt_opts.items():
                problem.add_option(k, v)
        except Exception as exc:  # bad option (TypeError from add_option), bad sizes
            return Result(Status.ERROR, f"Ipopt setup failed: {exc}", x0)

        tracer.t0 = w0 = time.perf_counter()
        cb.deadline = w0 + float(opts["max_time"])
        c0 = time.process_time()
        try:
            x, info = problem.solve(x0, lagrange=lagrange, zl=zl, zu=zu)
        except Exception as exc:  # an evaluator raised inside a callback
            return Result(Status.ERROR, f"Ipopt failed: {type(exc).__name__}: {exc}", x0,
                          wall_time=time.perf_counter() - w0,
                          cpu_time=time.process_time() - c0, trace=tracer.rows,
                          iterations=cb.last_iter)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        problem.close()

        code = int(info["status"])
        name, status = IPOPT_STATUS.get(code, (f"status {code}", Status.ERROR))
        msg = info.get("status_msg", b"")
        msg = msg.decode(errors="replace") if isinstance(msg, bytes) else str(msg)
        if code == 5 and cb.out_of_time:  # our stop, not the user's: a time limit
            status = Status.TIME_LIMIT
            msg = (f"stopped by robobench at the wall-clock max_time "
                   f"{float(opts['max_time']):g} s (Ipopt {self.versions()[0]} counts CPU time)")
        x = np.asarray(x, float)
        lam_g = np.asarray(info["mult_g"], float).reshape(-1)
        lam_x = np.asarray(info["mult_x_U"], float) - np.asarray(info["mult_x_L"], float)
        n_fixed = 0
        if np.all(np.isfinite(x)) and np.all(np.isfinite(lam_g)):
            lam_x, n_fixed = recover_fixed_multipliers(nlp, x, lam_g, lam_x)
        return Result(
            status=status, message=f"{name}: {msg}", x=x, lam_g=lam_g, lam_x=lam_x,
            f=float(info["obj_val"]), iterations=cb.last_iter, wall_time=wall, cpu_time=cpu,
            trace=tracer.rows,
            solver_specific={"return_code": code, "return_status": name, "warm": warm,
                             "ipopt_options": {k: v for k, v in ipopt_opts.items()},
                             "fixed_multipliers_recovered": n_fixed},
        )
