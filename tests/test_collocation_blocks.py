"""The mapped construction (collocation_blocks) against the point-by-point one
(collocation_pointwise) on models that use every feature of the OCP: the same variables,
bounds, start, rows (in order), pairs, and the same f, g and derivatives at random points."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robobench.nlp import INF, compile_nlp
from robobench.problems.collocation import (
    OCP,
    BoundaryConstraint,
    Complementarity,
    EventConstraint,
    PathConstraint,
    PointVarBound,
    TerminalConstraint,
    transcribe,
)


def _pendulum_ocp(t_branch: bool = False) -> OCP:
    """A 2-link toy with every feature: dynamics, time-dependent cost and rows, point
    variables with a pair, rows at points/collocation/grid, events, terminal and boundary."""
    pref = ca.SX.sym("pref", 2)

    def dyn(q, v, u):
        return ca.vertcat(u[0] - ca.sin(q[0]) - 0.1 * v[0], u[1] - ca.cos(q[1]) * v[0])

    def running(q, v, u, t):
        if t_branch and t > 0.5:  # a Python branch on t: needs numeric times
            return ca.sumsqr(u)
        return ca.sumsqr(u) + (1 + t) * ca.sumsqr(q - pref)

    def grid_row(q, v, u, w, t):
        return q[0] - t

    ocp = OCP(nq=2, nu=2, T=1.0, dynamics=dyn, running_cost=running,
              terminal_cost=lambda q, v: ca.sumsqr(v),
              point_cost=lambda q, v, u, w, t: 1e-2 * ca.sumsqr(w) + 1e-3 * t * w[0],
              path_constraints=[
                  PathConstraint(lambda q, v, u, w, t: ca.vertcat(q[0] + q[1], v[0] * t),
                                 [-3.0, -INF], [3.0, 5.0], "sum", "points"),
                  PathConstraint(lambda q, v, u, w, t: w[1] - ca.sin(q[1]), 0.0, 0.0,
                                 "w1", "collocation"),
                  PathConstraint(grid_row, -INF, 1.5, "grid row", "grid")],
              complementarity=[Complementarity(lambda q, v, u, w, t: w[0],
                                               lambda q, v, u, w, t: 1.2 - ca.cos(q[0]) - t * 0.1,
                                               "c")],
              terminal_constraints=[TerminalConstraint(lambda q, v: q[0] ** 2 - 0.5, 0, 0, "T")],
              boundary_constraints=[BoundaryConstraint(lambda q0, v0, qT, vT: vT - v0, 0, 0,
                                                       "periodic v")],
              events=[EventConstraint(0.5, lambda q, v, u, w: q[1] - 0.3, -0.1, 0.1, "mid")],
              nw=2, w_lb=[0.0, -2.0], w_ub=[5.0, 2.0], w_guess=[0.1, 0.0],
              w_bounds=[PointVarBound(0.5, [np.nan, 0.0], [np.nan, 0.0])],
              q0=[0.1, 0.2], v0=[0.0, 0.0], q_lb=[-2.0, -2.5], q_ub=[2.0, 2.5],
              v_lb=-4.0, v_ub=4.0, u_lb=-10.0, u_ub=10.0, q_guess=lambda t: [0.1 + t, 0.2],
              p=pref, p0=np.array([0.3, -0.1]))
    return ocp


CASES = [dict(poly="standard", at_grid=True), dict(poly="lagrange", at_grid=True),
         dict(poly="chebyshev", at_grid=False, fix_initial="rows"),
         dict(poly="standard", at_grid=False, state_bounds_at="grid"),
         dict(poly="lagrange", at_grid=True, state_bounds_at="grid", N=2),
         dict(poly="scaled", at_grid=True)]


def _pair(case: dict, form: str, t_branch: bool = False):
    case = dict(case)
    N = case.pop("N", 6)
    sba = case.pop("state_bounds_at", "points")
    out = []
    for c in ("blocks", "pointwise"):
        ocp = _pendulum_ocp(t_branch)
        ocp.state_bounds_at = sba
        if not case.get("at_grid"):
            ocp.events = []
            ocp.w_bounds = []
        d = transcribe(ocp, N, case.get("poly", "standard"), at_grid=case["at_grid"],
                       fix_initial=case.get("fix_initial", "bounds"), construction=c)
        out.append((d, compile_nlp(d, form)))
    return out


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b), initial=0.0) / max(1.0, np.max(np.abs(b), initial=0.0)))


@pytest.mark.parametrize("form", ["product-eq", "lin-fukushima:1e-3", "fischer-burmeister"])
@pytest.mark.parametrize("case", CASES)
def test_blocks_equal_pointwise(case: dict, form: str) -> None:
    (db, a), (dp, b) = _pair(case, form)
    assert db.elements and not dp.elements
    assert (a.n, a.m, a.meta.n_comp) == (b.n, b.m, b.meta.n_comp)
    for k in ("lbx", "ubx", "lbg", "ubg", "x0"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.comp_plain == b.comp_plain and a.comp_side_rows == b.comp_side_rows
    rng = np.random.default_rng(3)
    for _ in range(2):
        x = a.x0 + 0.3 * rng.standard_normal(a.n)
        lam = rng.standard_normal(a.m)
        assert _rel(a.f_raw(x), b.f_raw(x)) < 1e-12
        assert _rel(a.g_raw(x), b.g_raw(x)) < 1e-12
        assert _rel(a.grad_raw(x), b.grad_raw(x)) < 1e-12
        assert _rel(a.jac_raw(x).toarray(), b.jac_raw(x).toarray()) < 1e-12
        assert _rel(a.hess_lag_raw(x, lam, 0.7).toarray(),
                    b.hess_lag_raw(x, lam, 0.7).toarray()) < 1e-12
        for ja, jb in zip(a.comp_jacobians(x), b.comp_jacobians(x), strict=True):
            assert _rel(ja.toarray(), jb.toarray()) < 1e-12


def test_numeric_time_falls_back_to_pointwise() -> None:
    """A callable that branches on t in Python cannot take a symbolic time: the same NLP
    is built point by point (no elements)."""
    (db, a), (_, b) = _pair(dict(poly="standard", at_grid=False), "product-eq", t_branch=True)
    assert not db.elements
    x = a.x0 + 0.1
    assert _rel(a.g_raw(x), b.g_raw(x)) == 0.0
