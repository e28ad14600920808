"""How long kkt.verify takes on real problems (``robobench bench-verify``).

For each problem: build it, solve it once with a real solver (its point and multipliers), then
time kkt.verify on that point with the returned multipliers and without them (the sparse
least-squares fallback), each with and without the second-order test, ``repeat`` times; the
medians are what the command prints. A benchmark, not a test: timings depend on the machine.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

from robobench.kkt import verify
from robobench.problems import build_problem
from robobench.solvers import get_solver

DEFAULT_PROBLEMS = ("cartpole-swingup:N=100", "cartpole-swingup:N=1000",
                    "arm-two-walls:friction=noslip")


@dataclass
class VerifyTiming:
    problem: str
    n: int
    m: int
    build_s: float
    solve_s: float
    solver_status: str
    multipliers: str          # returned | none
    second_order: bool
    median_s: float
    runs: int
    verified: bool
    second_order_verdict: str
    source: str


def bench_verify(problems: tuple[str, ...] = DEFAULT_PROBLEMS, solver: str = "ipopt",
                 repeat: int = 5, max_time: float = 600.0) -> list[VerifyTiming]:
    out = []
    for pid in problems:
        t0 = time.perf_counter()
        nlp = build_problem(pid)
        build_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = get_solver(solver)().solve(nlp, nlp.x0, None, None, {"max_time": max_time})
        solve_s = time.perf_counter() - t0
        for mult in ("returned", "none"):
            lam = (res.lam_g, res.lam_x) if mult == "returned" else (None, None)
            for so in (False, True):
                times = []
                for _ in range(repeat):
                    t = time.perf_counter()
                    v = verify(nlp, res.x, *lam, second_order=so)
                    times.append(time.perf_counter() - t)
                out.append(VerifyTiming(pid, nlp.n, nlp.m, build_s, solve_s, res.status.value,
                                        mult, so, statistics.median(times), repeat,
                                        v.verified, v.second_order, v.stationarity_source))
    return out
