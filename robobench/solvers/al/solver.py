"""robobench's own augmented Lagrangian solver ``al``: the adapter (options, restart, end game).

Formulation (model.py): every row of g gets a slack ``lbg <= s <= ubg`` (fixed for equality
rows), ``L_A(x, s; lam, mu) = f - lam'(c - s) + mu/2 ||c - s||^2``, bounds on x and s are kept
by projection and never penalised, and the slacks are eliminated by the magic step
``s = P(c - lam/mu)``. Each outer iteration minimises L_A over the box with an inner solver
(``newton`` by default, inner_newton.py; ``tron``, ``active-set``, ``lbfgsb``, ``slsqp``) to
``||P(x - grad) - x|| <= omega_k`` and then updates multipliers, penalty and tolerances by a
rule (penalty.py: Nocedal & Wright's Algorithm 17.4 = LANCELOT, or ALGENCAN's); the loop
itself is outer.py, with the Newton acceleration on the KKT system of kkt_newton.py. It stops
when ``||c - s||_inf <= eta*`` and the projected gradient ``<= omega*``.

By default the rows are scaled by ``1 / max(1, ||J_i(x0)||_inf)`` (``scaling=rows``; model.py,
docs/al.md section 1); convergence also checks the unscaled residual.

Multipliers are returned in robobench's convention (L = f + lam_g'g + lam_x'x): ``lam_g =
-(lam - mu (c - s))`` and ``lam_x`` the part of the gradient the box projection absorbs
(model.py, ``nlp_multipliers``).

Failure detection: ``mu > mu_max`` or ``stall_increases`` penalty increases in a row without
reducing ``||c - s||`` give ``infeasible``; the outer budget ``max_iter``, the per-solve inner
cap ``max_inner`` and ``max_time`` (the inner solver gets the remaining time) give ``max_iter``
and ``time_limit``. A run that ends on such a test but within ``acceptable_tol`` is reported
``acceptable``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy

import robobench
from robobench.nlp import NLP
from robobench.solvers.al import complementarity as comp
from robobench.solvers.al import end_game, structure
from robobench.solvers.al.inner import INNER_SOLVERS, preload
from robobench.solvers.al.model import ALModel
from robobench.solvers.al.outer import accelerates, outer_loop, summed, work_of
from robobench.solvers.al.penalty import PENALTY_RULES
from robobench.solvers.al.warm import WARM_MODES
from robobench.solvers.base import OptionSpec, Result, Solver, Status, Tracer

preload()

#: Nocedal & Wright's first penalty: the restart after an infeasible end (``_restart_small``)
NW_MU0 = 10.0
#: penalty increases without progress that end the large-start run (then the restart)
LARGE_START_STALL = 3


class ALSolver(Solver):
    """The study's augmented Lagrangian (module docstring; docs/al.md)."""

    name = "al"
    description = ("robobench's augmented Lagrangian: slacks + magic step, bound-constrained "
                   "inner solver (projected Newton by default), LANCELOT / Nocedal-Wright "
                   "outer loop, Newton acceleration on the KKT system")
    accepts_duals = True
    options = {
        "inner": OptionSpec(str, "newton", "inner bound-constrained solver", INNER_SOLVERS),
        "penalty": OptionSpec(str, "nw", "penalty/multiplier rule: nw = Nocedal-Wright Alg. "
                              "17.4 (LANCELOT), algencan = Birgin-Martinez", PENALTY_RULES),
        "warm": OptionSpec(str, "auto", "initial multipliers: primal (0), primal-dual "
                           "(lam_g0), lsq (least-squares fit); auto = primal-dual if lam_g0 "
                           "is given, else primal", WARM_MODES),
        "mu0": OptionSpec(float, 0.0, "initial penalty; 0 = auto: nw with newton 1e4 "
                          "(10 on problems with complementarity pairs), 10 with the other "
                          "inner solvers; "
                          "Birgin-Martinez's formula for algencan"),
        "omega0": OptionSpec(float, 0.0, "nw: subproblem tolerance at the start, scaled by "
                             "mu0/mu after a penalty increase; 0 = auto: 1 for newton, else "
                             "1/mu0 (Nocedal & Wright)"),
        "omega_factor": OptionSpec(float, 0.0, "nw: reduction of the subproblem tolerance "
                                   "after a multiplier update; 0 = auto: 0.1 for newton, else "
                                   "1/mu (Nocedal & Wright)"),
        "mu_max": OptionSpec(float, 1e10, "penalty beyond which the problem is declared "
                             "infeasible"),
        "feas_tol": OptionSpec(float, 0.0, "final feasibility tolerance eta* on "
                               "||c - s||_inf; 0 = tol"),
        "max_inner": OptionSpec(int, 1000, "iteration cap of each inner solve"),
        "precond": OptionSpec(str, "none", "CG preconditioner of tron", ("none", "diag",
                                                                          "ichol")),
        "direct": OptionSpec(bool, True, "tron: take the Newton step on the face (dense "
                             "Cholesky, or SuperLU with its inertia for sparse models) when "
                             "the face Hessian is positive definite and the step is inside "
                             "the trust region, instead of iterating CG to it"),
        "hessian": OptionSpec(str, "auto", "curvature term: auto = gn for newton, pd for "
                              "tron; pd = Hessian of the "
                              "Lagrangian at the primal-dual (linearized) multiplier estimate, "
                              "primal = exact generalized Hessian of the AL, gn = Gauss-Newton on "
                              "the penalty (curvature at the outer multipliers lam; newton "
                              "only)", ("auto", "pd", "primal", "gn")),
        "scaling": OptionSpec(str, "rows", "constraint row scaling from the Jacobian at the "
                              "start: rows = divide each row by max(1, ||J_i||_inf)",
                              ("none", "rows")),
        "comp_polish": OptionSpec(bool, True, "complementarity end game (product "
                                  "transcriptions): solve the tightened problem of the "
                                  "identified branch from the AL's point "
                                  "(complementarity.py)"),
        "comp_early": OptionSpec(bool, True, "with comp_polish: try the end game during the "
                                 "outer loop too, once ||c - s|| <= 1e-3, on a copy of the "
                                 "model and its own time budget (end_game.py)"),
        "kkt_newton": OptionSpec(str, "auto", "Newton acceleration on the KKT system from "
                                 "the AL's point (kkt_newton.py, ALGENCAN's); auto = on with "
                                 "inner=newton on problems without complementarity pairs",
                                 ("auto", "on", "off")),
        "acceptable_tol": OptionSpec(float, 1e-6, "a run stopped by a budget or stall test "
                                     "within this feasibility and projected gradient is "
                                     "'acceptable'"),
        "stall_increases": OptionSpec(int, 10, "penalty increases without progress that "
                                      "declare infeasibility"),
        "lam_max": OptionSpec(float, 1e20, "multiplier safeguard: |lam| is clipped to it"),
    }

    @classmethod
    def versions(cls) -> tuple[str, str]:
        """The release; run keys also hold the digest of the whole al package's sources
        (solvers.adapter_digest), so an edited algorithm never reuses stored runs."""
        return (f"robobench-al {robobench.__version__}",
                f"scipy {scipy.__version__} / numpy {np.__version__}")

    def prepare(self, nlp: NLP, options: Mapping[str, Any] | None = None) -> None:
        """The pattern-only set-up of ``nlp`` (structure.py: index maps, the augmented
        systems' symbolic factorizations), kept for every later solve on it or a copy."""
        opts = self.check_options(options or {})
        structure.prepared(nlp, newton_inner=opts["inner"] == "newton",
                           kkt=accelerates(nlp, opts))

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        t0 = time.perf_counter()
        deadline = t0 + float(opts["max_time"])
        tracer = Tracer(nlp)
        model = ALModel(nlp)
        omega_star = float(opts["tol"])
        eta_star = float(opts["feas_tol"]) or omega_star
        verbose = bool(opts["verbose"])
        run = end_game.Settings(opts, tracer, omega_star, eta_star, verbose)
        early = end_game.EarlyEndGame(nlp, run, t0) if opts["comp_polish"] and \
            opts["comp_early"] and comp.applies(nlp) else None
        x = model.project(np.asarray(x0, float))
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                large = self._large_start(nlp, opts)
                first = {**opts, "stall_increases": min(int(opts["stall_increases"]),
                                                        LARGE_START_STALL)} if large else opts
                res = outer_loop(nlp, model, x, lam_g0, first, tracer, deadline,
                                  omega_star, eta_star, verbose, early)
                if res.status == Status.INFEASIBLE and large:
                    res = self._restart_small(nlp, x, lam_g0, opts, tracer, deadline,
                                              omega_star, eta_star, verbose, res)
                    model = self._restart_model
                ended_early = early is not None and early.kept_at is not None
                if opts["comp_polish"] and comp.applies(nlp) and not ended_early and \
                        res.status not in (Status.ERROR, Status.TIME_LIMIT):
                    res = end_game.polish(nlp, model, res, run, deadline)
                if early is not None and early.tries:
                    res.solver_specific["early_end_game"] = early.tries
                end_game.renumber(tracer)  # one numbering over every run the trace holds
                return res
            except (FloatingPointError, np.linalg.LinAlgError, ValueError,
                    ZeroDivisionError) as exc:
                end_game.renumber(tracer)
                return Result(Status.ERROR, f"{type(exc).__name__}: {exc}", x,
                              trace=tracer.rows)

    @staticmethod
    def _large_start(nlp: NLP, opts: dict[str, Any]) -> bool:
        """The run used newton's large automatic first penalty (NEWTON_SCHEDULE)."""
        return opts["inner"] == "newton" and opts["penalty"] == "nw" and \
            not float(opts["mu0"]) and not nlp.meta.n_comp

    def _restart_small(self, nlp: NLP, x: np.ndarray, lam_g0: np.ndarray | None,
                       opts: dict[str, Any], tracer: Tracer, deadline: float,
                       omega_star: float, eta_star: float, verbose: bool, first: Result
                       ) -> Result:
        """After an ``infeasible`` end from the large first penalty, one more run from the
        start with Nocedal & Wright's ``mu0 = 10``. A large first penalty makes the first
        subproblem nearly ``min ||c||^2``, which can end at an infeasible stationary point of
        the violation (arm-ig, 6 of 50 random starts; with mu0 = 10 all six converge in 17-21
        gradients), while a small one lets the objective steer. Both runs' work is counted."""
        self._restart_model = model = ALModel(nlp)
        res = outer_loop(nlp, model, model.project(x), lam_g0,
                          {**opts, "mu0": NW_MU0}, tracer, deadline, omega_star, eta_star,
                          verbose)
        total = summed(work_of(first), work_of(res))
        info = {**res.solver_specific, "restart": f"mu0 = {NW_MU0:g} after: {first.message}"}
        return Result(**{**res.__dict__, **total, "trace": tracer.rows,
                         "solver_specific": info})
