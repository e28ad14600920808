"""Test-only solvers that misbehave on purpose: a robobench plugin file.

conftest.py loads it in the test process; subprocess tests pass ``--plugin tests/faulty.py``
(the same route a user's plugin takes). Each misbehaviour must cost exactly one stored failed
row, never the study.
"""

from __future__ import annotations

import ctypes
import os
import time

import numpy as np

from robobench.solvers import register_solver
from robobench.solvers.base import Result, Solver, Status, Tracer


class GoodSolver(Solver):
    """Projected gradient descent on bound-constrained problems: a real, tiny solver."""

    name = "test-good"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        x = x0.copy()
        k = 0
        for k in range(20000):  # noqa: B007 - k is the iteration count
            g = nlp.grad(x)
            xn = np.clip(x - 1e-3 * g, nlp.lbx, nlp.ubx)
            if np.max(np.abs(xn - x)) < 1e-13:
                break
            x = xn
        return Result(Status.CONVERGED, "projected gradient", x, np.zeros(nlp.m),
                      None, iterations=k + 1)


class SegfaultSolver(Solver):
    name = "test-segfault"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        tracer = Tracer(nlp)
        tracer.add(7, nlp.f(x0), 0.5, 0.25)
        ctypes.string_at(0)  # dereference NULL: SIGSEGV
        raise AssertionError("unreachable")


class HangSolver(Solver):
    name = "test-hang"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        tracer = Tracer(nlp)
        for k in range(3):
            tracer.add(k, nlp.f(x0), 1.0, 1.0)
        while True:
            time.sleep(0.05)


class RaiseSolver(Solver):
    name = "test-raise"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        raise ZeroDivisionError("deliberate failure inside the solver")


class NaNSolver(Solver):
    name = "test-nan"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        return Result(Status.CONVERGED, "claims success", np.full(nlp.n, np.nan))


class ExitSolver(Solver):
    name = "test-exit"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        os._exit(3)


class MemorySolver(Solver):
    name = "test-memory"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        hog = []
        while True:
            hog.append(np.ones(50_000_000))  # 400 MB a step, until the cap stops it


class LiarSolver(Solver):
    """Claims convergence at the start point: the KKT check must not believe it."""

    name = "test-liar"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        return Result(Status.CONVERGED, "optimal (not really)", x0.copy())


class PatientSolver(Solver):
    """Tiny gradient steps until its own max_time runs out: returns its last iterate with
    status time_limit, as a real solver does when the runner hands it the run's time."""

    name = "test-patient"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        x = x0.copy()
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < opts["max_time"]:
            x = np.clip(x - 1e-9 * nlp.grad(x), nlp.lbx, nlp.ubx)
            k += 1
            time.sleep(0.01)
        return Result(Status.TIME_LIMIT, f"max_time {opts['max_time']:.6g} s reached", x,
                      iterations=k)


class DualLiarSolver(Solver):
    """Claims convergence at mpcc-toy's (0, 0) (f = 2, not B-stationary) with multipliers that
    used to fool the verifier: lam_x = (2, 2) of the wrong sign, scaled away by lam_g = 1e8 on
    the degenerate product row."""

    name = "test-dual-liar"

    def _solve(self, nlp, x0, lam_g0, lam_x0, opts):
        return Result(Status.CONVERGED, "optimal (with made-up multipliers)", np.zeros(nlp.n),
                      np.full(nlp.m, 1e8), np.full(nlp.n, 2.0))


FAULTY = {c.name: c.__name__ for c in (GoodSolver, SegfaultSolver, HangSolver, RaiseSolver,
                                       NaNSolver, ExitSolver, MemorySolver, LiarSolver,
                                       PatientSolver, DualLiarSolver)}

for _cls in (GoodSolver, SegfaultSolver, HangSolver, RaiseSolver, NaNSolver, ExitSolver,
             MemorySolver, LiarSolver, PatientSolver, DualLiarSolver):
    register_solver(_cls.name, _cls)
