"""Solver.prepare: the CasADi adapters build their nlpsol ahead of the runs, and a solve with
any time budget reuses it (the driver prepares before forking; bench/worker.prepare_for)."""

from __future__ import annotations

import pytest

from robobench.bench.spec import RunSpec
from robobench.bench.worker import prepare_for
from robobench.problems.registry import build_problem
from robobench.solvers import casadi_solvers as cs
from robobench.solvers import get_solver


@pytest.mark.parametrize("name", ["casadi-ipopt", "casadi-fatrop"])
def test_prepare_builds_what_solve_uses(name: str) -> None:
    cls = get_solver(name)
    if not cls.available()[0]:
        pytest.skip(cls.available()[1])
    cs._CACHE.clear()
    nlp = build_problem("arm-reach:N=4")
    cls().prepare(nlp, {"max_time": 50.0})
    assert len(cs._CACHE) == 1
    built = next(iter(cs._CACHE.values()))
    res = cls().solve(nlp.copy(), nlp.x0, options={"max_time": 7.0})
    assert len(cs._CACHE) == 1 and next(iter(cs._CACHE.values())) is built
    assert res.status.value == "converged"


def test_prepare_for_a_spec_and_the_default_hook() -> None:
    if not get_solver("casadi-ipopt").available()[0]:
        pytest.skip("casadi-ipopt unavailable")
    cs._CACHE.clear()
    spent = prepare_for(RunSpec("t", "arm-reach:N=4", "casadi-ipopt", start="reference"))
    assert spent > 0 and len(cs._CACHE) == 1
    # adapters without set-up to do keep the default (nothing); a bad spec is left to the run
    assert prepare_for(RunSpec("t", "arm-reach:N=4", "al")) >= 0
    assert prepare_for(RunSpec("t", "arm-reach:N=4", "casadi-ipopt",
                               options={"no_such_option": 1})) >= 0
    assert len(cs._CACHE) == 1
