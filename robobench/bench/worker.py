"""One run, start to finish, inside a worker process: build, start, solve, verify, make the row.

The worker never writes to the store (the driver does, atomically), so a worker that dies
mid-run leaves nothing half-written. Solver time is the adapter's own timing of the solve;
verification (kkt.py) is timed separately as ``verify_time``.

Two stages, two budgets: :func:`execute` hands the solver's payload (point, status, counters,
trace) to ``send`` before verification starts, so a verification that crashes or runs out of
its own budget (bench/executor.py) never costs the solve. The solver is given the run's
remaining wall-clock time as its own ``max_time`` (:func:`solver_options`), so a solver that
runs out of time returns its last iterate instead of being killed with nothing stored.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
import traceback
from typing import Any

import numpy as np

from robobench import __version__
from robobench.bench.spec import MPCC_HOMOTOPY, RunSpec, transcription
from robobench.kkt import Verification, verify
from robobench.nlp import NLP, Counters
from robobench.problems import build_problem
from robobench.problems.gait import problem_metrics
from robobench.solvers import get_solver
from robobench.solvers.base import Result, Solver, Status

HOMOTOPY_EPS = tuple(10.0 ** -k for k in range(0, 9))  # 1, 0.1, ..., 1e-8

#: the solver's own time limit is the run's remaining wall-clock time less this margin: a
#: fraction of the limit, at least MAX_TIME_MARGIN_MIN seconds (iteration granularity, and
#: sending the result back)
MAX_TIME_MARGIN = 0.1
MAX_TIME_MARGIN_MIN = 0.5


def contact_mode(nlp: NLP, x: np.ndarray | None, tol: float = 1e-6) -> str:
    """The branch a run ended on (robobench.problems.mpcc.contact_mode); "" without a point."""
    if x is None or not np.all(np.isfinite(x)):
        return ""
    from robobench.problems.mpcc import contact_mode as mode

    return mode(nlp, x, tol)


def solved_flag(ver: Verification) -> bool:
    """Success as the reports count it (``solved``): first-order verified (for MPCCs the
    residual included, kkt.Tolerances.mpcc) and a second-order test that did not fail. How
    close the objective came to the best known value is a separate measure (``best``, built by
    the report from ``f``, ``f_best`` and the study's best verified value)."""
    return bool(ver.verified) and ver.second_order != "fail"


def solver_options(options: dict[str, Any], remaining: float) -> dict[str, Any]:
    """The options the solver gets: the spec's, with ``max_time`` no later than the run's
    remaining wall-clock time less the margin (the spec's own options, and so the run key,
    are untouched)."""
    margin = max(MAX_TIME_MARGIN_MIN, MAX_TIME_MARGIN * remaining)
    cap = max(0.1, remaining - margin)
    out = dict(options)
    try:
        own = float(out.get("max_time", math.inf))
    except (TypeError, ValueError):
        return out  # the adapter reports the bad value
    out["max_time"] = min(own, cap)
    return out


def build_for(spec: RunSpec) -> NLP:
    nlp = build_problem(spec.problem, transcription(spec.formulation))
    if spec.disturbance:
        nlp = nlp.disturb(spec.disturbance, spec.seed)
    return nlp


def prepare_for(spec: RunSpec) -> float:
    """The solver's :meth:`Solver.prepare` for a run, in the driver before the fork (its
    set-up, e.g. a CasADi nlpsol, is then inherited by the run); seconds spent. A failure here
    is left for the run itself to meet and report."""
    t0 = time.perf_counter()
    try:
        cls = get_solver(spec.solver)
        if cls.prepare is not Solver.prepare and cls.available()[0]:
            cls().prepare(build_for(spec), solver_options(spec.options, spec.timeout))
    except Exception:  # noqa: BLE001 - the run reports it, with its own limits
        pass
    return time.perf_counter() - t0


def start_point(nlp: NLP, spec: RunSpec, warm: dict[str, Any] | None
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    if spec.start == "reference":
        return nlp.x0.copy(), None, None
    if spec.start == "random":
        return nlp.random_start(spec.seed), None, None
    if warm is None or warm.get("x") is None:
        raise RuntimeError(f"warm start from {spec.warm_from!r}: the reference run is not "
                           "stored or has no solution")
    x0 = np.asarray(warm["x"], float)
    lg = None if warm.get("lam_g") is None else np.asarray(warm["lam_g"], float)
    lx = None if warm.get("lam_x") is None else np.asarray(warm["lam_x"], float)
    if lg is not None and lg.size != nlp.m:
        lg = None
    if lx is not None and lx.size != nlp.n:
        lx = None
    return x0, lg, lx


def _solve_homotopy(solver, nlp: NLP, x0, lg0, lx0, options) -> tuple[Result, NLP]:
    """relax-homotopy: Scholtes relaxations eps = 1, 0.1, ..., 1e-8, each warm-started from the
    last (Posa et al.; NOSNOC). Counters, iterations and times are totals over the sequence."""
    total = Counters()
    wall = cpu = 0.0
    iters = inner = cg = 0
    trace: list[dict[str, float]] = []
    res = None
    stage = nlp
    x, lg, lx = x0, lg0, lx0
    budget = float(options.get("max_time", math.inf))
    for k, eps in enumerate(HOMOTOPY_EPS):
        left = budget - wall
        if k and left <= 0:
            break  # the stages share the time budget: the last stage's result (and NLP) stands
        stage = nlp.with_eps(eps)
        res = solver.solve(stage, x, lg, lx, {**options, "max_time": left}
                           if math.isfinite(budget) else options)
        # this stage's rows continue the sequence: offsets are the totals of earlier stages
        it0 = trace[-1]["iteration"] + 1 if trace else 0
        g0, t0 = total.n_grad, wall
        trace += [{**row, "iteration": row.get("iteration", 0) + it0,
                   "n_grad": row.get("n_grad", 0) + g0, "time": row.get("time", 0.0) + t0,
                   "stage": k} for row in res.trace]
        total.add(res.counters)
        wall += res.wall_time
        cpu += res.cpu_time
        iters += res.iterations
        inner += res.inner_iterations
        cg += res.cg_iterations
        if res.x is None or not np.all(np.isfinite(res.x)):
            break
        x, lg, lx = res.x, res.lam_g, res.lam_x
    assert res is not None
    res.counters = total.as_dict()
    res.wall_time, res.cpu_time = wall, cpu
    res.iterations, res.inner_iterations, res.cg_iterations = iters, inner, cg
    res.trace = trace
    res.message = f"homotopy stage eps={stage.eps_comp:g}: {res.message}"
    return res, stage


def execute(spec: RunSpec, warm: dict[str, Any] | None = None,
            send: Any = None, started: float | None = None) -> dict[str, Any]:
    """Run one spec and return {"row": ..., "trace": [...]}; exceptions become error rows.

    ``started`` is when the run's wall clock started (problem construction included; default:
    now). With ``send``, the solver's payload is sent before verification starts and the
    verification's fields after it ({"verification": {...}}): the driver keeps the first
    whatever becomes of the second."""
    t_start = time.perf_counter() if started is None else started
    row: dict[str, Any] = base_row(spec)
    try:
        nlp = build_for(spec)
        row.update(meta_fields(nlp))
        x0, lg0, lx0 = start_point(nlp, spec, warm)
        row["x0"] = x0
        cls = get_solver(spec.solver)
        ok, why = cls.available()
        if not ok:
            raise RuntimeError(f"solver {spec.solver!r} is unavailable: {why}")
        solver = cls()
        options = solver_options(spec.options, spec.timeout - (time.perf_counter() - t_start))
        if spec.formulation == MPCC_HOMOTOPY:
            res, nlp = _solve_homotopy(solver, nlp, x0, lg0, lx0, options)
        else:
            res = solver.solve(nlp, x0, lg0, lx0, options)
    except Exception as exc:
        row.update(status=Status.ERROR.value, message=f"{type(exc).__name__}: {exc}",
                   error_reason=_short_tb(exc), verified=False, solved=False)
        return {"row": row, "trace": []}
    row.update(result_fields(res))
    row.update(verified=False, solved=False, f=res.f, f_best=nlp.meta.f_best,
               verify_reason="not verified yet")
    payload = {"row": row, "trace": res.trace}
    if send is not None:
        send(payload)
    fields = verification_fields(nlp, res)
    row.update(fields)
    if send is not None:
        send({"verification": fields})
    return payload


def verification_fields(nlp: NLP, res: Result) -> dict[str, Any]:
    """The row's verification columns for a solver's result (kkt.verify, timed)."""
    t_v = time.perf_counter()
    ver = verify(nlp, res.x, res.lam_g, res.lam_x)
    out: dict[str, Any] = {"verify_time": time.perf_counter() - t_v, **ver.as_row()}
    f = ver.f if np.isfinite(ver.f) else res.f
    fb = nlp.meta.f_best
    out.update(f=f, solved=solved_flag(ver), f_best=fb,
               obj_gap=(f - fb) if fb is not None and np.isfinite(f) else None,
               contact_mode=contact_mode(nlp, res.x))
    out["problem_metrics"] = problem_metrics(nlp, res.x, out["solved"])
    return out


def base_row(spec: RunSpec) -> dict[str, Any]:
    from robobench.bench.environment import thread_settings

    return {
        "run_key": spec.key, "study": spec.study, "problem": spec.problem,
        "problem_name": spec.problem.partition(":")[0], "formulation": spec.formulation,
        "solver": spec.solver, "solver_options": spec.options_json(), "start": spec.start,
        "seed": spec.seed, "disturbance": spec.disturbance, "warm_from": spec.warm_from,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "robobench_version": __version__, "threads": thread_settings(),
        "timeout": spec.timeout, "error_reason": "",
    }


def meta_fields(nlp: NLP) -> dict[str, Any]:
    m = nlp.meta
    return {"family": m.family, "robot": m.robot, "n": m.n, "m": m.m, "n_eq": m.n_eq,
            "n_comp": m.n_comp, "f_best": m.f_best}


def result_fields(res: Result) -> dict[str, Any]:
    c = res.counters
    status = res.status.value if isinstance(res.status, Status) else str(res.status)
    return {
        "status": status, "message": str(res.message)[:2000], "x": res.x,
        "lam_g": res.lam_g, "lam_x": res.lam_x, "iterations": res.iterations,
        "inner_iterations": res.inner_iterations, "cg_iterations": res.cg_iterations,
        "n_f": c.get("n_f", 0), "n_grad": c.get("n_grad", 0), "n_g": c.get("n_g", 0),
        "n_jac": c.get("n_jac", 0), "n_hess": c.get("n_hess", 0), "counting": res.counting,
        "eval_time": float(c.get("eval_time", math.nan)),
        "solver_specific": _json_or_empty(res.solver_specific),
        "wall_time": res.wall_time, "cpu_time": res.cpu_time,
        "solver_version": res.solver_version, "library_version": res.library_version,
    }


def _json_or_empty(d: dict[str, Any]) -> str:
    """The solver-specific record as JSON (values that are not JSON become strings)."""
    import json

    try:
        return json.dumps(d or {}, sort_keys=True, default=str)[:20000]
    except (TypeError, ValueError):
        return "{}"


def _short_tb(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"[:2000]
