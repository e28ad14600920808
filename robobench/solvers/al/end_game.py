"""When al runs its complementarity end game, and what it keeps (docs/al.md section 11).

complementarity.py holds the method (branch identification, the tightened problem TNLP, the
multiplier map); this module decides when to run it and whether its point replaces the AL's:

- :func:`polish`, after the outer loop, on its result;
- :class:`EarlyEndGame`, during the outer loop, once the AL's point is nearly feasible.
  After al has found the contact schedule, the rest of its run only tightens the products,
  the slow part of an AL on complementarity rows (their Jacobian rows vanish at biactive
  pairs, the multipliers grow like ``1/t`` and the penalty climbs): on
  quadruped-walk:N=10,periodic=1 the outer loop ran about 400 s, mostly subproblems that hit
  the inner cap, and the tightened problem then took 22 s from its last point
  (docs/locomotion.md). An early try runs on a copy of the model under its own time budget;
  when its point is not kept the outer loop goes on where it was (the evaluations the try
  spent stay counted).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from robobench.nlp import NLP
from robobench.solvers.al import complementarity as comp
from robobench.solvers.al.model import ALModel
from robobench.solvers.al.outer import NEWTON_SCHEDULE, outer_loop, summed, work_of
from robobench.solvers.base import Result, Status, Tracer

#: end-game statuses whose point replaces the AL's: an ``acceptable`` tightened solve (within
#: acceptable_tol, complementarity exact) beats an AL point whose pairs are off by more than
#: acceptable_tol, which no verifier accepts (quadruped-walk:N=10,periodic=1: max_iter at
#: min(G, H) 1.2e-5, its tightened solve ended acceptable and was thrown away)
POLISH_KEPT = (Status.CONVERGED, Status.ACCEPTABLE)
#: an early try starts once ||c - s||_inf is at most this ...
EARLY_RESIDUAL = 1e-3
#: ... and another only after ||c - s||_inf fell by this factor since the last try
EARLY_RETRY = 0.1
#: inner-solve statuses after which the AL is not struggling (no early try)
INNER_DONE = ("converged", "accelerated")
#: an early try gets max(EARLY_MIN_TIME, EARLY_TIME_SHARE * time spent so far) seconds: a
#: wrong schedule costs at most half again the run so far
EARLY_MIN_TIME, EARLY_TIME_SHARE = 10.0, 0.5
#: the TNLP starts from the AL's multipliers mapped onto its rows (tightened_multipliers)
MAP_MULTIPLIERS = True
#: ... and, where outer.py's auto schedule applies (inner=newton, penalty=nw, mu0 0), at the
#: penalty of problems without pairs (NEWTON_SCHEDULE), not at their 10: its pairs are
#: fixed, so the reason for 10 (a large first penalty pins degenerate product rows to the
#: branch nearest the start) is gone, and at 10 the subproblem, started at a near-KKT point
#: with good multipliers, walked away from it (quadruped-walk:N=10,periodic=1,
#: walk6/cycle20-final seed 0: f 0.47 -> 2.58 in one inner solve; from 1e4 the TNLP ended
#: acceptable in 18 s, 108 inner iterations)
TIGHTENED_MU0 = NEWTON_SCHEDULE["mu0"]

@dataclass
class Settings:
    """What a tightened solve needs from the run that calls it."""

    opts: dict[str, Any]
    tracer: Tracer
    omega_star: float
    eta_star: float
    verbose: bool

    @property
    def tol(self) -> float:
        return float(self.opts["acceptable_tol"])


@dataclass
class Tightened:
    """One solve of the tightened problem, and whether its point may replace the AL's."""

    nlp: NLP
    pol: Result
    branch: comp.Branch
    sides: tuple[np.ndarray, np.ndarray]
    info: dict[str, Any]

    @property
    def stationary(self) -> bool:
        return bool(self.info["strongly_stationary"])

    def kept(self, eta_star: float, tol: float) -> bool:
        """Converged or acceptable, strongly stationary, and ``min(G, H)`` within the solve's
        own feasibility: a row side is fixed only to eta* when it converged, to
        acceptable_tol when it ended acceptable."""
        limit = eta_star if self.pol.status == Status.CONVERGED else tol
        return self.stationary and self.info["comp_residual_after"] <= limit

    def result(self, counts: dict[str, int], trace: list[dict[str, Any]]) -> Result:
        """The TNLP's point as the run's result, with the product transcription's multipliers
        and the work of every run that led to it."""
        pol = self.pol
        lam_g, lam_x = comp.original_multipliers(self.nlp, self.branch, pol.lam_g, pol.lam_x,
                                                 *self.sides)
        before, after = self.info["comp_residual_before"], self.info["comp_residual_after"]
        return Result(**{**pol.__dict__, **counts, "lam_g": lam_g, "lam_x": lam_x,
                         "trace": trace,
                         "message": f"{pol.message} (complementarity end game: "
                                    f"min(G, H) {before:.1e} -> {after:.1e})",
                         "solver_specific": {**pol.solver_specific, "polish": self.info}})


def solve_tightened(nlp: NLP, model: ALModel, x: np.ndarray, lam_g: np.ndarray | None,
                    sides: tuple[np.ndarray, np.ndarray], run: Settings, deadline: float
                    ) -> Tightened | str:
    """The TNLP of the branch identified from ``sides`` (the pairs at ``x``), solved on
    ``model`` by the outer loop from ``x`` and ``lam_g``; a reason string instead when the
    identification moves the point too far to start from (comp.START_RESIDUAL)."""
    before = comp.comp_residual(*sides)
    branch = comp.identify(*sides)
    popts = {**run.opts, "scaling": "none", "warm": "primal-dual"}
    if TIGHTENED_MU0 and popts["inner"] == "newton" and popts["penalty"] == "nw" and \
            not float(popts["mu0"]):
        popts["mu0"] = TIGHTENED_MU0
    with comp.Tightened(nlp, model, branch):
        x0 = model.project(x)
        start = model.residual_norm_unscaled(x0)
        if not start <= comp.START_RESIDUAL:
            return f"start residual {start:.1e}"
        lam0 = lam_g if lam_g is None or not MAP_MULTIPLIERS else \
            comp.tightened_multipliers(nlp, branch, lam_g, *sides)
        pol = outer_loop(nlp, model, x0, lam0, popts, run.tracer, deadline, run.omega_star,
                         run.eta_star, run.verbose)
    after_sides = comp.side_values(nlp, model, pol.x)
    stationary = pol.status in POLISH_KEPT and comp.strongly_stationary(
        nlp, branch, pol.lam_g, pol.lam_x, run.tol)
    info = {"comp_residual_before": before,
            "comp_residual_after": comp.comp_residual(*after_sides),
            "polish_status": pol.status.value, "polish_iterations": pol.iterations,
            "biactive": int(np.count_nonzero(branch.fix_G & branch.fix_H)),
            "strongly_stationary": bool(stationary)}
    return Tightened(nlp, pol, branch, after_sides, info)


def renumber(tracer: Tracer) -> None:
    """One iteration numbering over every run the trace holds."""
    for i, row in enumerate(tracer.rows):
        row["iteration"] = i


def polish(nlp: NLP, model: ALModel, res: Result, run: Settings, deadline: float) -> Result:
    """The end game after the outer loop: the TNLP of the branch identified at ``res.x``,
    from there; its solution replaces ``res`` when :meth:`Tightened.kept` (or the path point
    of a B-stationary limit passed its check). It runs only when some pair is farther than
    ``acceptable_tol`` from complementarity: below that the tightened problem costs more outer
    iterations than it buys (arm-two-walls N = 50: 270 inner iterations to go from 5e-8 to
    4e-10, then not converged)."""
    sides = comp.side_values(nlp, model, res.x)
    before = comp.comp_residual(*sides)
    if before <= run.tol:  # pairs already within 1e-6: keep
        return res
    got = solve_tightened(nlp, model, res.x, res.lam_g, sides, run, deadline)
    if isinstance(got, str):
        res.solver_specific["polish"] = {"comp_residual_before": before, "skipped": got}
        return res
    total = summed(work_of(res), work_of(got.pol))
    if got.pol.status in POLISH_KEPT and not got.stationary:
        near = _path_point(nlp, model, got.branch, got.pol.x, res, run.tol)
        if near is not None:
            info = {**got.info, "path_t": comp.PATH_T}
            return Result(**{**res.__dict__, **total, **near, "trace": run.tracer.rows,
                             "solver_specific": {**res.solver_specific, "polish": info}})
    if not got.kept(run.eta_star, run.tol):
        res.solver_specific["polish"] = got.info
        return Result(**{**res.__dict__, **total, "trace": run.tracer.rows})
    return got.result(total, run.tracer.rows)


def _path_point(nlp: NLP, model: ALModel, branch: comp.Branch, x_lim: np.ndarray,
                res: Result, tol: float) -> dict[str, Any] | None:
    """complementarity.path_point, kept only if the product transcription's KKT residuals
    there (one counted gradient and Jacobian) are within ``tol``."""
    got = comp.path_point(nlp, branch, x_lim, res.x, res.lam_g)
    if got is None:
        return None
    x, lam_g, _ = got
    x = model.project(x)
    gf, J, _ = model.derivatives(x)
    viol = model.violation_unscaled(x)
    r = gf + (J.T @ (lam_g / model.dg) if nlp.m else 0.0)
    lam_x = model.pg_vector(x, r) - r  # the part the box absorbs, as in nlp_multipliers
    stat = float(np.abs(r + lam_x).max(initial=0.0))
    if not (viol <= tol and stat <= tol):
        return None
    return {"x": x, "lam_g": lam_g, "lam_x": lam_x, "f": model.f_value(x),
            "status": Status.ACCEPTABLE,
            "message": f"acceptable: the limit of the AL path is only B-stationary (no KKT "
                       f"multipliers of the product rows); returned its point at min(G, H) ~ "
                       f"{comp.PATH_T:g}: ||g viol|| {viol:.1e}, stationarity {stat:.1e}"}


class EarlyEndGame:
    """The end game tried during the outer loop (module docstring), called by outer_loop
    after each outer iteration it :meth:`wants`.

    A try needs the pairs farther than acceptable_tol from complementarity (closer, the AL
    converges by itself or the final polish skips them too) and a TNLP start within
    comp.START_RESIDUAL; it runs on ``model.spawn()``, so the AL's own model, multipliers and
    caches are untouched, and its point is returned only when :meth:`Tightened.kept`. Failed
    tries are listed in the result's ``solver_specific["early_end_game"]``."""

    def __init__(self, nlp: NLP, run: Settings, t0: float):
        self.nlp, self.run, self.t0 = nlp, run, t0
        self.tried_at = np.inf
        self.tries: list[dict[str, Any]] = []
        #: the outer iteration whose try was kept (the run's result is the TNLP's), or None
        self.kept_at: int | None = None

    def wants(self, rn: float, inner_status: str) -> bool:
        """After an outer iteration whose inner solve did not converge (it hit the inner cap
        or stalled: the AL has started to struggle), at ``||c - s||_inf = rn``. Where
        the subproblems still converge the AL is on its way and a try is overhead
        (arm-two-walls:N=20: 43 gradients without tries, 288 with the inner status
        ignored, a failed try and then a kept one)."""
        return inner_status not in INNER_DONE and rn <= EARLY_RESIDUAL and \
            rn <= EARLY_RETRY * self.tried_at

    def __call__(self, model: ALModel, x: np.ndarray, lam_g: np.ndarray, rn: float,
                 outer: int, deadline: float) -> Tightened | None:
        """A try at ``x`` (the AL's point after outer iteration ``outer``, multipliers
        ``lam_g`` in the NLP's convention): the kept TNLP solve, or None. The TNLP starts
        its own penalty schedule, as the final polish does: started at the AL's penalty it
        ran past mu_max (mpcc-dempe with max_inner=5, from mu 1e9)."""
        sides = comp.side_values(self.nlp, model, x)
        if comp.comp_residual(*sides) <= self.run.tol:
            return None
        now = time.perf_counter()
        budget = min(deadline, now + max(EARLY_MIN_TIME, EARLY_TIME_SHARE * (now - self.t0)))
        # the copy keeps the AL's row scaling: on the NLP's own rows the tightened solves
        # were slower (quadruped-walk:N=10,periodic=1 seeds 7, 9, 11: 245 s instead of 223 s,
        # 177 s instead of 148 s, no verdict changed)
        got = solve_tightened(self.nlp, model.spawn(), x, lam_g, sides, self.run, budget)
        if isinstance(got, str):  # cheap (one evaluation of g): not counted as a try
            return None
        self.tried_at = rn
        got.info.update(early_outer=outer, feas_at_try=float(rn),
                        seconds=time.perf_counter() - now)
        if got.kept(self.run.eta_star, self.run.tol):
            got.info["early_tries_failed"] = len(self.tries)
            self.kept_at = outer
            return got
        self.tries.append(got.info)
        if self.run.verbose:
            print(f"al      early end game at outer {outer}: {got.pol.status.value}, "
                  f"min(G, H) {got.info['comp_residual_after']:.1e}, not kept")
        return None
