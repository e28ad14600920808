"""Run keys cover what was solved: the problem's digest and the solver's version."""

from __future__ import annotations

import dataclasses
import pickle
import subprocess
import sys

import casadi as ca
import numpy as np

from robobench import solvers
from robobench.bench.spec import RunSpec
from robobench.nlp import ProblemDef
from robobench.problems.digest import definition_digest
from robobench.problems.registry import problem_definition, problem_digest

X = ca.SX.sym("x", 2)


def small(**change) -> ProblemDef:
    x = X
    base = dict(name="t", family="classic", x=x, f=(x[0] - 1) ** 2 + x[1] ** 2, g=x[0] + x[1],
                lbg=np.array([1.0]), ubg=np.array([1.0]), lbx=-np.ones(2), ubx=np.ones(2),
                x0=np.zeros(2))
    base.update(change)
    return ProblemDef(**base)


def test_digest_follows_expressions_bounds_and_start_but_not_plot_data():
    x = X
    d0 = definition_digest(small())
    y = ca.SX.sym("x", 2)  # new symbols, the same expressions: the same digest
    assert definition_digest(small(x=y, f=(y[0] - 1) ** 2 + y[1] ** 2, g=y[0] + y[1])) == d0
    changed = [small(f=(x[0] - 1) ** 2 + 2 * x[1] ** 2), small(g=x[0] - x[1]),
               small(lbx=-2 * np.ones(2)), small(ubg=np.array([2.0])),
               small(x0=np.array([0.0, 0.5])), small(f_best=0.5),
               small(start_lb=-0.5 * np.ones(2))]
    digests = {definition_digest(d) for d in changed}
    assert d0 not in digests and len(digests) == len(changed)
    assert definition_digest(small(info={"times": [0, 1]})) == d0


def test_problem_digest_is_the_same_in_another_process():
    here = [problem_digest(p) for p in ("arm-ig", "quadruped-ig-mpcc", "mpcc-bard1")]
    code = ("from robobench.problems.registry import problem_digest as d;"
            "print(' '.join(d(p) for p in ('arm-ig', 'quadruped-ig-mpcc', 'mpcc-bard1')))")
    there = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, timeout=120).stdout.split()
    assert there == here and len(set(here)) == 3
    assert problem_digest("arm-ig:target=1") != problem_digest("arm-ig")


def test_the_key_holds_the_digest_and_the_solver_version(monkeypatch):
    spec = RunSpec("s", "hs071", "slsqp")
    fields = spec.key_fields()
    assert fields["problem_digest"] == definition_digest(problem_definition("hs071"))
    cls = solvers.get_solver("slsqp")
    assert fields["solver_version"] == "/".join(
        [*cls.versions(), f"adapter {solvers.adapter_digest(cls)}"])
    assert len(solvers.adapter_digest(cls)) == 10
    key = spec.key
    solvers.solver_version.cache_clear()
    monkeypatch.setattr(cls, "versions", classmethod(lambda c: ("9.9", "scipy 99")))
    try:
        assert RunSpec("s", "hs071", "slsqp").key != key  # a new solver version: new runs
    finally:
        monkeypatch.undo()
        solvers.solver_version.cache_clear()
    assert RunSpec("s", "hs071", "slsqp").key == key


def test_an_edited_adapter_does_not_reuse_stored_runs(monkeypatch):
    """The adapter's source is part of the key: an adapter whose status mapping was fixed
    (casadi-fatrop read CasADi's return_status, 1 on every failure) must run again."""
    key = RunSpec("s", "hs071", "slsqp").key
    solvers.solver_version.cache_clear()
    monkeypatch.setattr(solvers, "adapter_digest", lambda cls: "0123456789")
    try:
        assert RunSpec("s", "hs071", "slsqp").key != key
    finally:
        monkeypatch.undo()
        solvers.solver_version.cache_clear()
    assert RunSpec("s", "hs071", "slsqp").key == key


def test_the_key_travels_with_the_spec_and_ignores_timeout_and_phase():
    spec = RunSpec("s", "hs071", "slsqp", seed=3)
    key = spec.key
    clone = pickle.loads(pickle.dumps(spec))
    assert clone._key == key  # a worker uses the driver's key, never recomputes it
    assert dataclasses.replace(spec, timeout=5.0, phase=1).key == key
    assert dataclasses.replace(spec, seed=4).key != key


def test_an_unavailable_solver_keys_as_unavailable():
    class Missing(solvers.Solver):
        name = "test-missing-backend"

        @classmethod
        def available(cls):
            return False, "backend not installed"

        @classmethod
        def versions(cls):
            raise AssertionError("an unavailable adapter is never asked for versions")

    solvers.register_solver(Missing.name, Missing)
    assert RunSpec("s", "hs071", Missing.name).key_fields()["solver_version"] == "unavailable"
