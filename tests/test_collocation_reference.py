"""The collocation NLPs against the reference recorded before the construction was rewritten
(tests/data/collocation_reference.json, made by tests/data/make_collocation_reference.py):
the same transcription (sizes, bounds, f, g and the gradient at x0 and at a perturbed point, to
1e-10 relative) and the same local solution of every solver that solved it then (f to 1e-6).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from robobench.kkt import verify
from robobench.problems.registry import build_problem
from robobench.solvers import get_solver

DATA = json.loads((pathlib.Path(__file__).parent / "data" / "collocation_reference.json")
                  .read_text())
PROBLEMS = sorted(DATA["problems"])
#: solvers re-run here (slsqp takes a minute on the arm problems: only on block-1d)
RERUN = {"al": "*", "ipopt": "*", "casadi-ipopt": "*", "slsqp": "block-1d:N=10"}


def _close(a, b, rtol: float) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    scale = np.maximum(1.0, np.abs(b))
    err = np.abs(a - b) / scale
    assert np.all(err <= rtol), f"max relative error {err.max():.3g} at {int(err.argmax())}"


def _perturbed(nlp) -> np.ndarray:
    rng = np.random.default_rng(DATA["seed"])
    return nlp.x0 + DATA["perturb"] * rng.standard_normal(nlp.n)


@pytest.mark.parametrize("pid", PROBLEMS)
def test_same_transcription(pid: str) -> None:
    ref = DATA["problems"][pid]
    nlp = build_problem(pid)
    assert (nlp.n, nlp.m, nlp.meta.n_comp) == (ref["n"], ref["m"], ref["n_comp"])
    for k in ("lbg", "ubg", "lbx", "ubx"):
        assert np.array_equal(getattr(nlp, k), np.asarray(ref[k], float)), k
    _close(nlp.f_raw(nlp.x0), ref["f_x0"], 1e-10)
    _close(nlp.g_raw(nlp.x0), ref["g_x0"], 1e-10)
    xp = _perturbed(nlp)
    _close(nlp.f_raw(xp), ref["f_xp"], 1e-10)
    _close(nlp.g_raw(xp), ref["g_xp"], 1e-10)
    _close(nlp.grad_raw(xp), ref["grad_xp"], 1e-10)


#: only the solves that converged then: an 'acceptable' exit (al on the Lagrange basis, ipopt
#: with no-slip) ends on a borderline iterate that rounding-level differences of the
#: derivatives (1e-15 relative, the order of a sum) move across the verification tolerance
CASES = [(pid, s) for pid in PROBLEMS for s, sol in DATA["problems"][pid]["solutions"].items()
         if RERUN.get(s) in ("*", pid) and sol["status"] == "converged"]


@pytest.mark.parametrize(("pid", "solver"), CASES)
def test_same_solution(pid: str, solver: str) -> None:
    cls = get_solver(solver)
    ok, why = cls.available()
    if not ok:
        pytest.skip(why)
    nlp = build_problem(pid)
    res = cls().solve(nlp, nlp.x0, options={"max_time": 120})
    assert verify(nlp, res.x, res.lam_g, res.lam_x).verified
    _close(res.f, DATA["problems"][pid]["solutions"][solver]["f"], 1e-6)
