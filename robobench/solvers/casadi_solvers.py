"""CasADi ``nlpsol`` plugins: ipopt, sqpmethod, uno, alpaqa (fatrop: casadi_fatrop).

The driver they share (building and caching the nlpsol, ``prepare``, the iteration recorder,
counting, traces, the reordering Fatrop needs) is robobench/solvers/casadi_base.py, whose
docstring states the rules; this module holds the per-plugin configuration and reading.
"""

from __future__ import annotations

import ctypes
import math
import os
from typing import Any, ClassVar

import numpy as np

from robobench.nlp import NLP
from robobench.solvers.base import OptionSpec, Status
from robobench.solvers.casadi_base import (  # noqa: F401 - re-exported for callers and tests
    _CACHE,
    CACHE_SIZE,
    WARM_PRIMAL_CHOICES,
    WARM_PRIMAL_DOC,
    CasadiSolver,
    Reorder,
    _casadi,
    _casadi_dir,
    _lib_version,
    _quiet,
    _vec,
)
from robobench.solvers.ipopt import (
    IPOPT_STATUS_BY_NAME,
    LINEAR_SOLVERS,
    WARM_CHOICES,
    WARM_DOC,
    ipopt_warm_options,
)


# ------------------------------------------------------------------------------------------
# ipopt
# ------------------------------------------------------------------------------------------
class CasadiIpopt(CasadiSolver):
    """Ipopt as bundled with CasADi (3.14.x), CasADi's own derivatives.

    Counting: n_f = nlp_f, n_grad = nlp_grad_f, n_g = nlp_g, n_jac = nlp_jac_g,
    n_hess = nlp_hess_l. CasADi's nlp_grad_f also outputs f as a by-product; it is not counted as
    an objective evaluation because Ipopt asks for f separately (eval_f), as it does via cyipopt.
    """

    name: ClassVar[str] = "casadi-ipopt"
    description: ClassVar[str] = "Ipopt bundled with CasADi (nlpsol 'ipopt')"
    plugin: ClassVar[str] = "ipopt"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = True
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_DOC, WARM_CHOICES),
        "mu_init": OptionSpec(float, 0.0, "initial barrier parameter; 0 = Ipopt's 0.1, or 1e-6 "
                              "for warm starts"),
        "linear_solver": OptionSpec(str, "default", "Ipopt's linear_solver ('default' = "
                                    "Ipopt's own choice, MUMPS in CasADi's build)",
                                    LINEAR_SOLVERS),
        "hessian": OptionSpec(str, "exact", "Ipopt's hessian_approximation",
                              ("exact", "limited-memory")),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _lib_version("ipopt")

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        # no max_wall_time: the iteration callback enforces max_time, so that the nlpsol built
        # once per problem before the runs (prepare) serves runs with any time budget
        ip: dict[str, Any] = {"tol": opts["tol"], "max_iter": opts["max_iter"],
                              "print_level": 5 if opts["verbose"] else 0,
                              "hessian_approximation": opts["hessian"]}
        if not opts["verbose"]:
            ip["sb"] = "yes"
        if opts["linear_solver"] != "default":
            ip["linear_solver"] = opts["linear_solver"]
        ip.update(ipopt_warm_options(warm, opts["mu_init"]))
        return {"ipopt": ip}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        return IPOPT_STATUS_BY_NAME.get(str(stats.get("return_status", "")), Status.ERROR)

    def trace(self, nlp: NLP, stats: dict[str, Any], rows: list[tuple[float, list[np.ndarray]]]
              ) -> list[dict[str, float]]:
        """Ipopt's own per-iteration values (the same ones its log prints), timed by the
        callback rows (one per iteration, iteration 0 included)."""
        it = stats.get("iterations") or {}
        obj = list(it.get("obj", []))
        if not obj:
            return super().trace(nlp, stats, rows)
        out = []
        for k, fk in enumerate(obj):
            out.append({"iteration": k, "f": float(fk),
                        "inf_pr": float(it["inf_pr"][k]), "inf_du": float(it["inf_du"][k]),
                        "n_grad": math.nan,
                        "time": rows[k][0] if k < len(rows) else math.nan,
                        "mu": float(it["mu"][k])})
        return out


# ------------------------------------------------------------------------------------------
# sqpmethod
# ------------------------------------------------------------------------------------------
QPSOLVERS = ("qrqp", "qpoases", "osqp")
_QP_QUIET: dict[str, dict[str, Any]] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "qpoases": {"printLevel": "none"},
    "osqp": {"osqp": {"verbose": False}},
}


class CasadiSqpmethod(CasadiSolver):
    """CasADi's own SQP (line search, exact Hessian by default) with a chosen QP solver.

    Counting: sqpmethod evaluates f and g together (nlp_fg, at line-search trial points) and
    f, grad f, g and the Jacobian together (nlp_jac_fg, at accepted points; its f and g are what
    the method uses there). So n_f = n_g = nlp_fg + nlp_jac_fg, n_grad = n_jac = nlp_jac_fg,
    n_hess = nlp_hess_l.
    """

    name: ClassVar[str] = "casadi-sqpmethod"
    description: ClassVar[str] = "CasADi sqpmethod (SQP, exact Hessian) with a QP solver"
    plugin: ClassVar[str] = "sqpmethod"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = True
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", "warm start: 'primal-dual' passes the multipliers as "
                           "sqpmethod's initial ones; 'none' and 'primal' start from x0 only; "
                           "'auto' = 'primal-dual' when multipliers are given", WARM_CHOICES),
        "qpsol": OptionSpec(str, "qrqp", "QP solver of the subproblems", QPSOLVERS),
        "hessian": OptionSpec(str, "exact", "sqpmethod's hessian_approximation",
                              ("exact", "limited-memory")),
        "convexify": OptionSpec(str, "none", "convexify_strategy for the exact Hessian "
                                "('none' = CasADi's default: the indefinite Hessian goes to the "
                                "QP solver as is)",
                                ("none", "eigen-clip", "eigen-reflect", "regularize")),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _casadi().__version__

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        v = bool(opts["verbose"])
        qp = {} if v else dict(_QP_QUIET.get(opts["qpsol"], {}))
        qp["error_on_fail"] = False  # a failed QP ends the SQP with a status, not an exception
        return {"qpsol": opts["qpsol"], "qpsol_options": qp, "max_iter": opts["max_iter"],
                "tol_pr": opts["tol"], "tol_du": opts["tol"],
                "hessian_approximation": opts["hessian"],
                "print_iteration": v, "print_header": v, "print_status": v,
                **({} if opts["convexify"] == "none" or opts["hessian"] != "exact"
                   else {"convexify_strategy": opts["convexify"]})}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        fg = int(stats.get("n_call_nlp_fg", 0))
        jfg = int(stats.get("n_call_nlp_jac_fg", 0))
        return {"n_f": fg + jfg, "n_grad": jfg, "n_g": fg + jfg, "n_jac": jfg,
                "n_hess": int(stats.get("n_call_nlp_hess_l", 0))}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        rs = str(stats.get("return_status", ""))
        if rs == "Solve_Succeeded" or (stats.get("success") and not rs):
            return Status.CONVERGED
        if rs == "Maximum_Iterations_Exceeded":
            return Status.MAX_ITER
        if str(stats.get("unified_return_status", "")) == "SOLVER_RET_INFEASIBLE":
            return Status.INFEASIBLE
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_qp": int(stats.get("n_call_QP", 0))}


# ------------------------------------------------------------------------------------------
# uno
# ------------------------------------------------------------------------------------------
UNO_PRESETS = ("filtersqp", "ipopt", "funnelsqp", "filterslp")


class CasadiUno(CasadiSolver):
    """Uno (unified SQP / interior-point framework) through CasADi, with a preset.

    Counting: one-to-one (nlp_f, nlp_grad_f, nlp_g, nlp_jac_g, nlp_hess_l); a Lagrangian
    gradient (nlp_grad_l, grad f + J' lam) counts once in n_grad and once in n_jac. The SQP
    presets solve their QPs with BQPD, which needs only Hessian-vector products
    (fwd1_nlp_grad_l): those are not Hessian evaluations and are reported separately as
    ``solver_specific["n_hess_prod"]``.

    Warm starts: the plugin accepts lam_g0/lam_x0 but (observed with Uno 2.7.2, all presets)
    does not use them, so this adapter declares no dual warm start.
    """

    name: ClassVar[str] = "casadi-uno"
    description: ClassVar[str] = "Uno through CasADi (preset filtersqp, ipopt, ...)"
    plugin: ClassVar[str] = "uno"
    accepts_duals: ClassVar[bool] = False
    uses_callback: ClassVar[bool] = True
    callback_first_iter: ClassVar[int] = 1
    #: CasADi's uno plugin hands its callback Uno's own multipliers (Uno's Lagrangian is
    #: f - lam' g); only the final output is converted to CasADi's sign (observed, 3.8.2)
    callback_lam_sign: ClassVar[float] = -1.0
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_PRIMAL_DOC, WARM_PRIMAL_CHOICES),
        "preset": OptionSpec(str, "filtersqp", "Uno preset (filtersqp = trust-region filter "
                             "SQP with BQPD, CasADi's default; ipopt = line-search filter "
                             "interior point)", UNO_PRESETS),
    }

    @classmethod
    def plugin_version(cls) -> str:
        lib = ctypes.CDLL(os.path.join(_casadi_dir(), "libuno.so"))
        v = [ctypes.c_int32(), ctypes.c_int32(), ctypes.c_int32()]
        lib.uno_get_version(*(ctypes.byref(a) for a in v))
        return ".".join(str(a.value) for a in v)

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        uno = {"preset": opts["preset"], "logger": "INFO" if opts["verbose"] else "SILENT",
               "print_solution": False, "primal_tolerance": opts["tol"],
               "dual_tolerance": opts["tol"], "max_iterations": opts["max_iter"],
               "time_limit": opts["max_time"]}  # Uno's time limit is CPU time
        return {"uno": uno}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        c = super().counters(stats)
        gl = int(stats.get("n_call_nlp_grad_l", 0))
        c["n_grad"] += gl
        c["n_jac"] += gl
        return c

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        rs = str(stats.get("return_status", ""))
        if rs == "Converged with feasible KKT point":
            return Status.CONVERGED
        if rs == "Converged with feasible FJ point":
            return Status.ACCEPTABLE  # Fritz John point: multipliers of f may be zero
        if rs in ("Converged with infeasible stationary point",
                  "Terminated with infeasible small step"):
            return Status.INFEASIBLE
        if str(stats.get("unified_return_status", "")) == "SOLVER_RET_LIMITED" \
                or rs == "Terminated with not optimal point":
            if int(stats.get("iter_count", 0)) >= opts["max_iter"]:
                return Status.MAX_ITER
            if wall >= opts["max_time"]:
                return Status.TIME_LIMIT
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_hess_prod": int(stats.get("n_call_fwd1_nlp_grad_l", 0)),
                "uno_primal_infeasibility": float(stats.get("primal_infeasbility", math.nan)),
                "uno_stationarity": float(stats.get("stationarity", math.nan)),
                "uno_complementarity": float(stats.get("complementarity", math.nan))}


# ------------------------------------------------------------------------------------------
# alpaqa
# ------------------------------------------------------------------------------------------
class CasadiAlpaqa(CasadiSolver):
    """alpaqa: augmented Lagrangian (ALM) outer loop, PANOC + L-BFGS inner solver.

    Counting, by what each plugin function evaluates: nlp_psi is the augmented Lagrangian value
    (one f and one g), nlp_grad_psi its value and gradient (f, g, grad f and a product J' y),
    nlp_grad_L the Lagrangian gradient (grad f and J' y). So n_f = nlp_f + nlp_psi +
    nlp_grad_psi, n_g = nlp_g + nlp_psi + nlp_grad_psi, n_grad = nlp_grad_f + nlp_grad_psi +
    nlp_grad_L, n_jac = nlp_jac_g + nlp_grad_psi + nlp_grad_L (a vector-Jacobian product counted
    as one Jacobian evaluation), n_hess = nlp_hess_L + nlp_hess_psi (products reported apart).

    The plugin reports no iteration count and calls no iteration callback: iterations = 0 and
    the trace is empty. It uses lam_g0 as its initial multiplier estimate y (bound multipliers
    are not an input of ALM/PANOC); its lam_x output is CasADi's reconstruction.
    """

    name: ClassVar[str] = "casadi-alpaqa"
    description: ClassVar[str] = "alpaqa (ALM + PANOC/L-BFGS) through CasADi"
    plugin: ClassVar[str] = "alpaqa"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = False
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", "warm start: 'primal-dual' passes lam_g0 as ALM's "
                           "initial y; 'auto' = 'primal-dual' when multipliers are given",
                           WARM_CHOICES),
        "inner_max_iter": OptionSpec(int, 0, "PANOC iteration limit per ALM subproblem "
                                     "(0 = the plugin's default)"),
        "lbfgs_memory": OptionSpec(int, 0, "L-BFGS memory of PANOC (0 = the plugin's default)"),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _lib_version("alpaqa")

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        alm = {"tolerance": opts["tol"], "dual_tolerance": opts["tol"],
               "max_iter": opts["max_iter"], "max_time": opts["max_time"],
               "print_interval": 1 if opts["verbose"] else 0}
        panoc: dict[str, Any] = {"print_interval": 0}
        if opts["inner_max_iter"] > 0:
            panoc["max_iter"] = opts["inner_max_iter"]
        al: dict[str, Any] = {"alm": alm, "panoc": panoc}
        if opts["lbfgs_memory"] > 0:
            al["lbfgs"] = {"memory": opts["lbfgs_memory"]}
        return {"alpaqa": al}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        def c(k: str) -> int:
            return int(stats.get(f"n_call_{k}", 0))

        psi, gpsi, gl = c("nlp_psi"), c("nlp_grad_psi"), c("nlp_grad_L")
        return {"n_f": c("nlp_f") + psi + gpsi, "n_grad": c("nlp_grad_f") + gpsi + gl,
                "n_g": c("nlp_g") + psi + gpsi, "n_jac": c("nlp_jac_g") + gpsi + gl,
                "n_hess": c("nlp_hess_L") + c("nlp_hess_psi")}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if stats.get("success"):
            return Status.CONVERGED
        unified = str(stats.get("unified_return_status", ""))
        if unified == "SOLVER_RET_LIMITED":  # ALM max_iter or max_time: tell them by the clock
            return Status.TIME_LIMIT if wall >= 0.99 * opts["max_time"] else Status.MAX_ITER
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_hess_prod": int(stats.get("n_call_nlp_hess_L_prod", 0))
                + int(stats.get("n_call_nlp_hess_psi_prod", 0)),
                "iterations_reported": False}


# fatrop lives in its own module (stage structure); re-exported for the registry's path
from robobench.solvers.casadi_fatrop import FATROP_STATUS, CasadiFatrop  # noqa: E402

__all__ = ["FATROP_STATUS", "CasadiAlpaqa", "CasadiFatrop", "CasadiIpopt", "CasadiSolver",
           "CasadiSqpmethod", "CasadiUno"]
