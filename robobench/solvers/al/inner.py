"""Inner bound-constrained solvers for ``min phi(x)  s.t.  lbx <= x <= ubx`` (see model.py).

Every inner solver stops when ``||P(x - grad phi) - x||_inf <= omega`` (the outer loop's
tolerance omega_k), after ``max_iter`` iterations (an inner loop always has a limit: scipy
#12513, Percival #167) or at the outer loop's deadline. All of them evaluate only through the
:class:`~robobench.solvers.al.model.ALModel`, hence only through the NLP's counted callbacks.

- ``tron``: Lin & Moré's projected trust-region Newton method (inner_tron.py), the default.
- ``active-set``: Newton on the free variables with a (nearly) exact trust-region step and a
  projected line search (inner_active.py), the study's dedicated solver.
- ``lbfgsb``: scipy's L-BFGS-B (Byrd, Lu, Nocedal & Zhu 1995) with ``pgtol = omega``.
- ``slsqp``: scipy's SLSQP (Kraft 1988) on the box, stopped by the same projected-gradient test.

An inner solver is created once per solve and keeps its state (trust radius, Cauchy step
length) from one outer iteration to the next.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, minimize

from robobench.solvers.al.model import ALModel

#: called after every inner iteration with the current x and its projected-gradient norm
IterCallback = Callable[[np.ndarray, float], None]

INNER_SOLVERS = ("newton", "tron", "active-set", "lbfgsb", "slsqp")


@dataclass
class InnerStats:
    """What one inner solve reports to the outer loop."""

    status: str  # converged | max_inner | time_limit | stalled | error
    iterations: int = 0
    cg_iterations: int = 0
    pg: float = float("inf")
    message: str = ""


class InnerSolver:
    """Interface: ``solve(x, omega, max_iter, deadline, on_iter) -> (x, InnerStats)``."""

    name = ""

    def __init__(self, model: ALModel, **options: object):
        self.model = model

    def solve(self, x: np.ndarray, omega: float, max_iter: int, deadline: float,
              on_iter: IterCallback) -> tuple[np.ndarray, InnerStats]:
        raise NotImplementedError


def trust_region_stop(pgn: float, omega: float, it: int, max_iter: int, deadline: float,
                      delta: float, x: np.ndarray) -> str | None:
    """The stopping test both trust-region inner solvers apply before each iteration:
    ``converged`` (projected gradient <= omega), ``max_inner``, ``time_limit``, or ``stalled``
    (radius below round-off of x); None to go on."""
    if pgn <= omega:
        return "converged"
    if it >= max_iter:
        return "max_inner"
    if time.perf_counter() > deadline:
        return "time_limit"
    if delta <= 1e-15 * max(1.0, float(np.abs(x).max(initial=0.0))):
        return "stalled"
    return None


class _ScipyInner(InnerSolver):
    """Shared driver for scipy.optimize methods: fun returns (phi, grad phi) from the model
    (so evaluations are counted by the NLP and cached on x), and a callback stops the method
    with StopIteration as soon as the projected gradient at its iterate is below omega."""

    method = ""

    def _options(self, omega: float, max_iter: int) -> dict[str, object]:
        raise NotImplementedError

    def solve(self, x: np.ndarray, omega: float, max_iter: int, deadline: float,
              on_iter: IterCallback) -> tuple[np.ndarray, InnerStats]:
        model = self.model
        pg0 = model.pg_norm(x)
        if pg0 <= omega:
            return x, InnerStats("converged", 0, 0, pg0)
        state = {"it": 0, "x": x.copy(), "pg": pg0, "status": "max_inner"}

        def callback(intermediate_result: object) -> None:
            xi = np.asarray(intermediate_result.x, float)  # type: ignore[attr-defined]
            xi = model.project(xi)
            state["it"] += 1
            pg = model.pg_norm(xi)  # xi was evaluated with its gradient by the method
            state["x"], state["pg"] = xi.copy(), pg
            on_iter(xi, pg)
            if pg <= omega:
                state["status"] = "converged"
                raise StopIteration
            if time.perf_counter() > deadline:
                state["status"] = "time_limit"
                raise StopIteration

        bounds = Bounds(model.lbx, model.ubx)
        res = minimize(model.obj_grad, x, jac=True, method=self.method, bounds=bounds,
                       callback=callback, options=self._options(omega, max_iter))
        xr = model.project(np.asarray(res.x, float))
        pg = model.pg_norm(xr)
        # the method may end on a point better than its last callback (or stop on its own test)
        if pg <= state["pg"] or model.obj(xr) <= model.obj(state["x"]):
            x_out = xr
        else:
            x_out, pg = state["x"], state["pg"]
        status = state["status"]
        if pg <= omega:
            status = "converged"
        elif status == "max_inner" and state["it"] < max_iter:
            status = "stalled"  # the method stopped on its own test before omega was reached
        return x_out, InnerStats(status, int(state["it"]), 0, pg, str(res.message))


class LbfgsbInner(_ScipyInner):
    """scipy L-BFGS-B: projected gradient tolerance pgtol = omega; the function-decrease test
    is set to a few ulps so that it is the projected gradient that stops it."""

    name = "lbfgsb"
    method = "L-BFGS-B"

    def _options(self, omega: float, max_iter: int) -> dict[str, object]:
        return {"gtol": omega, "ftol": 0.0, "maxiter": max_iter,
                "maxfun": 20 * max_iter, "maxcor": 10, "maxls": 30}


class SlsqpInner(_ScipyInner):
    """scipy SLSQP on the box (no general constraints: the AL carries them). SLSQP's own test is
    on the change of phi; it is set near round-off and the projected-gradient callback stops
    it."""

    name = "slsqp"
    method = "SLSQP"

    def _options(self, omega: float, max_iter: int) -> dict[str, object]:
        return {"ftol": 1e-16, "maxiter": max_iter}


def preload() -> None:
    """Import the Newton and TRON modules now: the benchmark driver imports the solver before
    it forks a worker per run, and a lazy import inside the solve cost every run 60 ms of
    its measured time (scipy.linalg, qdldl)."""
    from robobench.solvers.al import inner_active, inner_newton, inner_tron  # noqa: F401


def make_inner(name: str, model: ALModel, precond: str = "none",
               direct: bool = True, hessian: str = "pd") -> InnerSolver:
    """The inner solver called ``name`` (one of :data:`INNER_SOLVERS`)."""
    if name == "newton":
        from robobench.solvers.al.inner_newton import NewtonInner

        return NewtonInner(model, hessian=hessian)
    if name == "tron":
        from robobench.solvers.al.inner_tron import TronInner

        return TronInner(model, precond=precond, direct=direct, hessian=hessian)
    if name == "active-set":
        from robobench.solvers.al.inner_active import ActiveSetInner

        return ActiveSetInner(model)
    if name == "lbfgsb":
        return LbfgsbInner(model)
    if name == "slsqp":
        return SlsqpInner(model)
    raise ValueError(f"unknown inner solver {name!r}")
