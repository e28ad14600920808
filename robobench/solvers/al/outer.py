"""The outer loop of ``al``: inner solves of the AL subproblem, Newton acceleration attempts,
multiplier and penalty updates, and the stop tests (docs/al.md sections 2 and 13).

One call of :func:`outer_loop` is one run from a start point; the adapter (solver.py) calls it
once, or again for the restart with a small penalty and for the complementarity end game.
It returns the best iterate when the run does not converge, judged by
``max(||c-s||/eta*, pg/omega*)``, since multiplier updates after a stalled inner solve can
only drift.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from robobench.nlp import NLP
from robobench.solvers.al.inner import make_inner
from robobench.solvers.al.kkt_newton import Attempt, KKTNewton
from robobench.solvers.al.model import ALModel
from robobench.solvers.al.penalty import make_rule
from robobench.solvers.al.warm import initial_multipliers
from robobench.solvers.base import Result, Status, Tracer

if TYPE_CHECKING:
    from robobench.solvers.al.end_game import EarlyEndGame

#: consecutive outer iterations at the final tolerances without convergence before giving up
FINAL_STALL = 20
#: the nw schedule used with inner=newton when mu0, omega0, omega_factor are 0 (auto): a
#: large initial penalty and loose subproblems (docs/al.md section 2 gives the evidence);
#: the other inner solvers keep Nocedal & Wright's (10, 1/mu0, 1/mu)
NEWTON_SCHEDULE = {"mu0": 1e4, "omega0": 1.0, "omega_factor": 0.1}
#: ... except on problems with complementarity pairs, whose degenerate rows a large first
#: penalty pins to the branch nearest the start (docs/al.md section 2: MacMPEC 32/35 solved
#: with 1e4, 34/35 with 10)
NEWTON_MU0_COMP = 10.0
#: consecutive stalled inner solves at the final tolerances before giving up (an inner solver
#: that cannot reduce the projected gradient further, e.g. L-BFGS-B's line search at round-off)
FINAL_INNER_STALL = 3


#: a Result's counts of work, summed when one run continues another (restart, end game)
WORK = ("iterations", "inner_iterations", "cg_iterations")


def work_of(res: Result) -> dict[str, int]:
    return {key: getattr(res, key) for key in WORK}


def summed(*works: dict[str, int]) -> dict[str, int]:
    """The work of consecutive runs, as one run's."""
    return {key: sum(w[key] for w in works) for key in WORK}


def accelerates(nlp: NLP, opts: dict[str, Any]) -> bool:
    """Whether a run with these options uses the KKT Newton acceleration (``kkt_newton``):
    ``auto`` is on with the newton inner solver on problems without complementarity pairs."""
    mode = opts["kkt_newton"]
    if mode == "off" or not nlp.m:
        return False
    return mode == "on" or (opts["inner"] == "newton" and not nlp.meta.n_comp)


def _accelerator(nlp: NLP, model: ALModel, opts: dict[str, Any]) -> KKTNewton | None:
    """The KKT Newton acceleration of this run, or None."""
    return KKTNewton(model) if accelerates(nlp, opts) else None



def outer_loop(nlp: NLP, model: ALModel, x: np.ndarray, lam_g0: np.ndarray | None,
               opts: dict[str, Any], tracer: Tracer, deadline: float, omega_star: float,
               eta_star: float, verbose: bool, end_game: EarlyEndGame | None = None
               ) -> Result:
    """One run of the outer loop from x (module docstring): inner solves, Newton
    acceleration attempts, early complementarity end-game tries (``end_game``, end_game.py),
    multiplier and penalty updates, until a stop test."""
    model.set_scaling(x, opts["scaling"])
    lam, warm_used = initial_multipliers(model, x, lam_g0, opts["warm"])
    sched = {k: float(opts[k]) for k in NEWTON_SCHEDULE}
    if opts["inner"] == "newton" and opts["penalty"] == "nw":
        auto = {**NEWTON_SCHEDULE, "mu0": NEWTON_MU0_COMP} if nlp.meta.n_comp else \
            NEWTON_SCHEDULE
        sched = {k: v or auto[k] for k, v in sched.items()}
    rule = make_rule(opts["penalty"], omega_star, eta_star, float(opts["lam_max"]),
                     sched["omega0"], sched["omega_factor"])
    mu, omega, eta = rule.start(sched["mu0"], model.f_value(x),
                                model.infeasibility_at(x))
    if model.m == 0:  # nothing is penalised: one inner solve to the final tolerance
        omega = rule.omega = omega_star
    hessian = opts["hessian"]
    if hessian == "auto":
        hessian = "gn" if opts["inner"] == "newton" else "pd"
    inner = make_inner(opts["inner"], model, precond=opts["precond"],
                       direct=opts["direct"], hessian=hessian)
    max_inner = int(opts["max_inner"])
    newton = opts["inner"] == "newton"
    mu_max = float(opts["mu_max"])
    stall_limit = int(opts["stall_increases"])
    acc = float(opts["acceptable_tol"])
    lam = np.clip(lam, -rule.lam_max, rule.lam_max)
    model.set_multipliers(lam, mu)
    accel = _accelerator(nlp, model, opts)
    #: the AL's KKT residual when the last acceleration attempt failed: the next attempt
    #: waits until the AL has reduced it tenfold
    accel_failed_at = math.inf
    probed: list[Attempt] = []  # a probe's converged attempt, for the outer loop
    if accel is not None and hasattr(inner, "probe"):
        def probe(xp: np.ndarray) -> bool:
            att = accel.attempt(xp, model.first_order_multipliers(xp), omega_star, eta_star)
            if verbose:
                print(f"al      probe: {att.steps} step(s), converged {att.converged} "
                      f"({att.why})")
            if att.converged:
                probed.append(att)
            return att.converged
        inner.probe = probe

    counts = {"inner": 0, "outer": 0}

    def on_iter(xi: np.ndarray, pg: float) -> None:
        counts["inner"] += 1
        tracer.add(counts["inner"], model.f_value(xi), model.residual_norm(xi), pg,
                   mu=model.mu, outer=counts["outer"])

    tracer.add(0, model.f_value(x), model.residual_norm(x), model.pg_norm(x), mu=mu,
               outer=0)
    cg_total = 0
    increases = 0
    stall = 0
    final_stall = inner_stall = 0
    best_r = math.inf
    # the best iterate by max(||c-s||/eta*, pg/omega*): returned when the run does not
    # converge, since multiplier updates after a stalled inner solve can only drift
    best_merit = math.inf
    best: tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float] | None = None
    status: Status | None = None
    why = ""
    rn = pg = math.inf
    inner_status = ""
    y_acc: np.ndarray | None = None
    for k in range(1, int(opts["max_iter"]) + 1):
        counts["outer"] = k
        model.set_multipliers(lam, mu)
        x, st = inner.solve(x, omega, max_inner, deadline, on_iter)
        cg_total += st.cg_iterations
        inner_status = st.status
        r = model.residual(x)
        rn = float(np.abs(r).max()) if r.size else 0.0
        pg = st.pg
        lam_fo = lam - mu * r  # first-order update; -lam_g in robobench's sign
        if verbose:
            print(f"al {k:4d}  f={model.f_value(x):+.8e}  |c-s|={rn:.2e}  pg={pg:.2e}  "
                  f"mu={mu:.1e}  omega={omega:.1e}  eta={eta:.1e}  inner={st.iterations} "
                  f"({st.status})")
        if not (math.isfinite(rn) and math.isfinite(pg)):
            status, why = Status.ERROR, "non-finite residual or gradient"
            break
        # with row scaling the rule works on D (c - s); convergence also needs the
        # residual of the unscaled rows (D <= 1 only loosens it, by 1 / min D at most)
        if rn <= eta_star and pg <= omega_star and \
                model.residual_norm_unscaled(x) <= eta_star:
            status = Status.CONVERGED
            why = f"||c-s|| {rn:.1e} <= {eta_star:g}, projected gradient {pg:.1e} <= " \
                  f"{omega_star:g}"
            break
        if probed or accel is not None and max(rn, pg) <= 0.1 * accel_failed_at:
            att = probed[-1] if probed else accel.attempt(x, lam_fo, omega_star, eta_star)
            if verbose:
                print(f"al {k:4d}  kkt-newton: {att.steps} step(s), converged "
                      f"{att.converged} ({att.why})")
            if att.converged:
                x, y_acc = att.x, att.y
                rn, pg = att.feas, att.stat
                status = Status.CONVERGED
                why = f"{att.why}: ||c-s|| {rn:.1e} <= {eta_star:g}, projected " \
                      f"gradient {pg:.1e} <= {omega_star:g}"
                break
            accel_failed_at = max(rn, pg)
        if end_game is not None and end_game.wants(rn, st.status):
            got = end_game(model, x, model.nlp_multipliers(x, clip=rule.lam_max)[0], rn, k,
                           deadline)
            if got is not None:  # the tightened problem's point, with both runs' work
                here = dict(zip(WORK, (k, counts["inner"], cg_total), strict=True))
                return got.result(summed(here, work_of(got.pol)), tracer.rows)
        merit = max(rn / eta_star, pg / omega_star)
        if merit < best_merit:
            best_merit = merit
            best = (x.copy(), *model.nlp_multipliers(x, clip=rule.lam_max), rn, pg,
                    model.f_value(x))
        if st.status == "time_limit" or time.perf_counter() > deadline:
            status, why = Status.TIME_LIMIT, f"max_time {opts['max_time']:g} s reached"
            break
        progress = rn < 0.99 * best_r
        best_r = min(best_r, rn)
        upd = rule.update(rn, lam, lam_fo)
        lam, mu, omega, eta = upd.lam, upd.mu, upd.omega, upd.eta
        if upd.increased:
            increases += 1
            stall = 0 if progress else stall + 1
            if mu > mu_max:
                status, why = Status.INFEASIBLE, f"penalty {mu:.1e} > mu_max {mu_max:g} " \
                                                 f"with ||c-s|| = {rn:.1e}"
                break
            if stall >= stall_limit:
                status, why = Status.INFEASIBLE, f"{stall} penalty increases without " \
                                                 f"progress (||c-s|| = {rn:.1e})"
                break
        elif progress:
            stall = 0
        at_final = rule.at_final_tolerances()
        final_stall = final_stall + 1 if at_final else 0
        inner_stall = inner_stall + 1 if at_final and st.status == "stalled" else 0
        # a stall at the final tolerances within acceptable_tol ends the run at once: the
        # projected gradient is at the noise floor mu eps |J| of the multiplier estimate
        # (cart-pole: 1e-8 to 1e-7 at mu = 1e6) and more outer iterations only drift
        # (newton only: the scipy inner solvers stall earlier and sometimes recover)
        noise_floor = inner_stall and rn <= acc and pg <= acc and newton
        if final_stall >= FINAL_STALL or inner_stall >= FINAL_INNER_STALL or noise_floor:
            detail = st.message or "no progress"
            status, why = Status.MAX_ITER, f"stalled at the final tolerances " \
                                           f"(inner: {st.status}, {detail})"
            break
    else:
        status, why = Status.MAX_ITER, f"max_iter {opts['max_iter']} outer iterations"
    if y_acc is not None:  # converged by the Newton acceleration: its multipliers
        lam_g, lam_x = model.multipliers_from(x, y_acc, clip=rule.lam_max)
        fx = model.f_value(x)
    elif status == Status.CONVERGED or best is None:
        # the model still holds the last inner solve's (lam, mu): lam_g = -(lam - mu r)
        lam_g, lam_x = model.nlp_multipliers(x, clip=rule.lam_max)
        fx = model.f_value(x)
    else:
        x, lam_g, lam_x, rn, pg, fx = best
    # within acceptable_tol on the NLP's own rows too, as convergence is: with row scaling
    # the scaled residual can be ten times smaller (quadruped-walk:N=10,periodic=1, random
    # starts 7, 9, 11: tightened solves 'acceptable' at 1.4e-7 to 3.7e-7, unscaled 1.2e-6
    # to 3.4e-6, which the verifier rejects)
    if status in (Status.MAX_ITER, Status.INFEASIBLE) and rn <= acc and pg <= acc and \
            model.violation_unscaled(x) <= acc:
        why = f"{why}; within acceptable_tol: ||c-s|| {rn:.1e}, projected gradient {pg:.1e}"
        status = Status.ACCEPTABLE
    message = f"{status.value}: {why}; {counts['outer']} outer / {counts['inner']} inner"
    return Result(
        status=status, message=message, x=x.copy(), lam_g=lam_g, lam_x=lam_x,
        f=fx, iterations=counts["outer"], inner_iterations=counts["inner"],
        cg_iterations=cg_total, trace=tracer.rows,
        solver_specific={"inner": opts["inner"], "penalty": opts["penalty"],
                         "warm": warm_used, "mu_final": float(mu),
                         "penalty_increases": int(increases),
                         "inner_status_last": inner_status,
                         "direct_steps": int(getattr(inner, "direct_steps", 0)),
                         "factorizations": int(getattr(inner, "factorizations", 0)),
                         "regularized_steps": int(getattr(inner, "regularized", 0)),
                         "soc_steps": int(getattr(inner, "soc_steps", 0)),
                         "kink_rows": int(getattr(inner, "kink_rows", 0)),
                         "uncoupled_steps": int(getattr(inner, "uncoupled", 0)),
                         "kkt_newton_attempts": accel.attempts if accel else 0,
                         "kkt_newton_steps": accel.steps if accel else 0,
                         "feas_final": float(rn), "pg_final": float(pg)},
    )


