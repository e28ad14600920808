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


def test_al_prepare_shares_the_pattern_setup() -> None:
    """al's prepare builds the pattern-only structure (index maps, the augmented systems'
    symbolic LDL') once; solves on the NLP or a copy of it use that very object, and give the
    same result as a solve that builds its own (no state of one solve reaches the next)."""
    from robobench.solvers.al import structure
    from robobench.solvers.al.model import ALModel

    nlp = build_problem("cartpole-swingup")  # 250 variables: the sparse path
    alone = get_solver("al")().solve(nlp.copy(), nlp.x0)
    structure._CACHE.clear()
    get_solver("al")().prepare(nlp, {})
    built = structure.cached(nlp, dense=False)
    assert built is not None and set(built._systems) == {"inner", "kkt"}
    assert ALModel(nlp.copy()).structure is built
    runs = [get_solver("al")().solve(nlp.copy(), nlp.x0) for _ in range(2)]
    for res in runs:
        assert res.status.value == "converged"
        assert res.counters["n_grad"] == alone.counters["n_grad"]
        assert abs(res.f - alone.f) <= 1e-12 * max(1.0, abs(alone.f))
    other = build_problem("cartpole-swingup:N=30")
    assert structure.cached(other, dense=False) is None
