"""The collocation transcription: exactness on the block, quadrature, bases, layout, errors."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

from robobench.nlp import compile_nlp
from robobench.problems.collocation import (
    COLLOCATION_S,
    OCP,
    POLYS,
    BoundaryConstraint,
    EventConstraint,
    PathConstraint,
    PointVarBound,
    layout_of,
    transcribe,
)


def block_ocp(T: float = 1.0) -> OCP:
    return OCP(nq=1, nu=1, T=T, running_cost=lambda q, v, u, t: ca.sumsqr(u), q0=[0.0],
               v0=[0.0], qT=[1.0], vT=[0.0])


def solve_equality_qp(nlp) -> np.ndarray:
    """The exact solution of an equality-constrained QP whose fixed variables sit in lbx == ubx:
    one Newton step on the KKT system of the free variables (exact for a QP)."""
    fixed = nlp.lbx == nlp.ubx
    assert np.all(nlp.lbg == nlp.ubg), "not an equality QP"
    assert np.all(np.isinf(nlp.lbx[~fixed])) and np.all(np.isinf(nlp.ubx[~fixed]))
    x = np.where(fixed, nlp.lbx, 0.0)
    F = np.flatnonzero(~fixed)
    H = nlp.hess_lag_raw(x, np.zeros(nlp.m)).toarray()[np.ix_(F, F)]
    J = nlp.jac_raw(x).toarray()[:, F]
    K = np.block([[H, J.T], [J, np.zeros((nlp.m, nlp.m))]])
    rhs = -np.concatenate([nlp.grad_raw(x)[F], nlp.g_raw(x) - nlp.lbg])
    x[F] += np.linalg.solve(K, rhs)[: F.size]
    return x


@pytest.mark.parametrize("poly", POLYS)
@pytest.mark.parametrize("N", [1, 2, 3, 7])
def test_block_reproduces_analytic_solution(N: int, poly: str) -> None:
    """u = 6 - 12 t and J = 12 to 1e-8 for every N: the optimal q̈ is linear, so it lies in the
    cubic state space, and the piecewise-constant control equals it at the Gauss points."""
    d = transcribe(block_ocp(), N, poly)
    nlp = compile_nlp(d)
    x = solve_equality_qp(nlp)
    assert abs(nlp.f_raw(x) - 12.0) < 1e-8
    assert np.max(np.abs(nlp.g_raw(x) - nlp.lbg)) < 1e-10
    lay = layout_of(d)
    pts = lay.points(x)
    assert np.allclose(pts["u"][:, 0], 6 - 12 * pts["t"], atol=1e-8, rtol=0)
    t = np.linspace(0, 1, 101)
    q, qd, qdd = lay.state(x, t)
    assert np.allclose(q[:, 0], 3 * t**2 - 2 * t**3, atol=1e-8, rtol=0)
    assert np.allclose(qd[:, 0], 6 * t - 6 * t**2, atol=1e-8, rtol=0)
    assert np.allclose(qdd[:, 0], 6 - 12 * t, atol=1e-7, rtol=0)


def test_block_ipopt_matches_kkt_solve() -> None:
    nlp = compile_nlp(transcribe(block_ocp(T=2.0), 7))
    S = ca.nlpsol("s", "ipopt", {"x": nlp.sym_x, "f": nlp.sym_f, "g": nlp.sym_g,
                                 "p": nlp.sym_p},
                  {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes",
                   "ipopt.tol": 1e-12})
    r = S(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, p=nlp.p)
    assert abs(float(r["f"]) - 12.0 / 8.0) < 1e-8
    assert np.allclose(np.asarray(r["x"]).ravel(), solve_equality_qp(nlp), atol=1e-7)


@pytest.mark.parametrize("poly", POLYS)
def test_boundary_constraints_link_both_ends(poly: str) -> None:
    """A periodic block: q(T) = q(0) + 1, q̇(T) = q̇(0), q(0) = 0, q̇(0) free, min ∫u²: the
    optimum coasts, u = 0 and q = t / T (J = 0); without the q̇ row it could not be pinned."""
    T = 2.0
    ocp = OCP(nq=1, nu=1, T=T, running_cost=lambda q, v, u, t: ca.sumsqr(u), q0=[0.0],
              boundary_constraints=[BoundaryConstraint(
                  lambda q0, v0, qT, vT: ca.vertcat(qT - q0 - 1.0, vT - v0), 0.0, 0.0,
                  "periodic")])
    nlp = compile_nlp(transcribe(ocp, 3, poly))
    x = solve_equality_qp(nlp)
    assert abs(nlp.f_raw(x)) < 1e-12
    t = np.linspace(0, T, 31)
    q, qd, _ = layout_of(nlp.definition).state(x, t)
    assert np.allclose(q[:, 0], t / T, atol=1e-10) and np.allclose(qd[:, 0], 1 / T, atol=1e-10)


def test_grid_path_constraints_without_grid_points() -> None:
    """where="grid" rows exist at t_0..t_N even when no point variables sit there (they were
    silently dropped before): q(t_k) >= 0.9 t_k bends the block's path at the grid."""
    N = 4
    lift = [PathConstraint(lambda q, v, u, w, t: q - 0.9 * t, 0.0, np.inf, "above", "grid")]
    d = transcribe(OCP(nq=1, nu=1, T=1.0, running_cost=lambda q, v, u, t: ca.sumsqr(u),
                       q0=[0.0], v0=[0.0], qT=[1.0], vT=[0.0], path_constraints=lift), N)
    nlp = compile_nlp(d)
    assert nlp.m == compile_nlp(transcribe(block_ocp(), N)).m + N + 1
    S = ca.nlpsol("s", "ipopt", {"x": nlp.sym_x, "f": nlp.sym_f, "g": nlp.sym_g,
                                 "p": nlp.sym_p},
                  {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    r = S(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, p=nlp.p)
    q, _, _ = layout_of(d).state(np.asarray(r["x"]).ravel(), np.linspace(0, 1, N + 1))
    assert np.all(q[:, 0] >= 0.9 * np.linspace(0, 1, N + 1) - 1e-8)
    assert float(r["f"]) > 12.0 + 1e-3  # the free optimum 3t² - 2t³ is below 0.9 t at t = 1/4


def test_standard_coefficients_are_value_and_derivatives() -> None:
    """a = q(t_k), b = q̇(t_k): the fixed-by-bounds initial state is a_0, b_0."""
    d = transcribe(block_ocp(), 3)
    lay = layout_of(d)
    a0, b0 = lay.state_idx[0][0][0], lay.state_idx[0][1][0]
    assert d.lbx[a0] == d.ubx[a0] == 0.0 and d.lbx[b0] == d.ubx[b0] == 0.0
    x = np.random.default_rng(0).standard_normal(d.x.numel())
    C = lay.coefficients(x)
    q, qd, _ = lay.state(x, [k * lay.h for k in range(lay.N)])
    assert np.allclose(C[:, 0, 0], q[:, 0]) and np.allclose(C[:, 1, 0], qd[:, 0])


@pytest.mark.parametrize("poly", POLYS)
def test_quadrature_is_exact_for_polynomial_integrands(poly: str) -> None:
    """∫ q² + (q̇ u)² with q cubic and u piecewise constant, against a fine numeric integral of
    the same piecewise polynomials (degree 6: the default 4-point rule is exact)."""
    ocp = OCP(nq=2, nu=2, T=1.5,
              running_cost=lambda q, v, u, t: ca.sumsqr(q) + ca.sumsqr(v * u))
    d = transcribe(ocp, 3, poly)
    nlp = compile_nlp(d)
    x = np.random.default_rng(1).standard_normal(nlp.n)
    lay = layout_of(d)
    # 20-point Gauss-Legendre on every control half: exact for degree <= 39
    gx, gw = np.polynomial.legendre.leggauss(20)
    total = 0.0
    for k in range(lay.N):
        for s in range(2):
            a = k * lay.h + 0.5 * s * lay.h
            t = a + 0.25 * lay.h * (gx + 1)
            q, qd, _ = lay.state(x, t)
            u = lay.control(x, t)
            total += np.sum(0.25 * lay.h * gw * (np.sum(q**2, 1) + np.sum((qd * u) ** 2, 1)))
    assert nlp.f_raw(x) == pytest.approx(total, rel=1e-12)


def test_bases_and_initial_fixing_give_the_same_optimum() -> None:
    """The bases span the same cubic space, and bounds vs rows fix the same initial state."""
    def pendulum(q, v, u):
        return -9.81 * ca.sin(q) + u

    fs = []
    for poly in POLYS:
        for fix in ("bounds", "rows"):
            ocp = OCP(nq=1, nu=1, T=2.0, dynamics=pendulum,
                      running_cost=lambda q, v, u, t: ca.sumsqr(u), q0=[0.0], v0=[0.0],
                      qT=[np.pi], vT=[0.0], u_lb=-8, u_ub=8, q_guess=lambda t: [np.pi * t / 2])
            nlp = compile_nlp(transcribe(ocp, 8, poly, fix_initial=fix))
            S = ca.nlpsol("s", "ipopt", {"x": nlp.sym_x, "f": nlp.sym_f, "g": nlp.sym_g,
                                         "p": nlp.sym_p},
                          {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes",
                           "ipopt.tol": 1e-12})
            r = S(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, p=nlp.p)
            assert S.stats()["success"]
            fs.append(float(r["f"]))
    assert np.ptp(fs) < 1e-8 * max(fs)


def test_points_layout_and_events() -> None:
    ocp = OCP(nq=2, nu=2, T=1.0, nw=1, running_cost=lambda q, v, u, t: ca.sumsqr(u),
              q0=[0.0, 0.0], v0=[0.0, 0.0],
              path_constraints=[PathConstraint(lambda q, v, u, w, t: q[0], -1.0, 1.0,
                                               "box", where="collocation")],
              events=[EventConstraint(0.5, lambda q, v, u, w: q[1] - w[0], 0.0, 0.0)],
              w_bounds=[PointVarBound(1.0, [2.0], [2.0])])
    d = transcribe(ocp, 4, at_grid=True)
    lay = layout_of(d)
    assert len(lay.point_t) == 4 * 3 + 1
    assert lay.point_t[0] == 0.0 and lay.point_t[-1] == 1.0
    assert lay.point_t[1] == pytest.approx(COLLOCATION_S[0] * 0.25)
    j = lay.w_idx[-1][0]
    assert d.lbx[j] == d.ubx[j] == 2.0 and d.x0[j] == 2.0  # guess projected on the bound
    assert lay.point_index(0.5) == 6
    with pytest.raises(ValueError, match="no point at t=0.5"):
        transcribe(ocp, 4, at_grid=False)
    with pytest.raises(ValueError, match="kinematic"):
        transcribe(OCP(nq=2, nu=1, T=1.0), 2)


def test_jacobian_is_banded_and_sparse() -> None:
    ocp = OCP(nq=3, nu=3, T=1.0, running_cost=lambda q, v, u, t: ca.sumsqr(u),
              q0=np.zeros(3), v0=np.zeros(3), qT=np.ones(3))
    nlp = compile_nlp(transcribe(ocp, 20))
    J = sp.coo_matrix((np.ones(nlp.jac_rows.size), (nlp.jac_rows, nlp.jac_cols)),
                      shape=(nlp.m, nlp.n))
    assert J.nnz < 0.05 * nlp.n * nlp.m
    # every row touches at most two consecutive intervals (+ its controls)
    per_interval = 4 * 3 + 2 * 3
    span = np.array([np.ptp(J.col[J.row == r]) for r in range(nlp.m)])
    assert span.max() < 2 * per_interval


def test_layout_round_trips_through_plain_data() -> None:
    import json

    d = transcribe(block_ocp(), 3, "lagrange")
    info = json.loads(json.dumps(d.info))  # what a store keeps
    lay = layout_of(info)
    x = np.arange(d.x.numel(), dtype=float)
    assert np.allclose(lay.state(x, [0.3])[0], layout_of(d).state(x, [0.3])[0])


def test_scaled_basis_holds_the_monomials_scaled_by_the_interval() -> None:
    """poly=scaled: per interval the variables are (a, b, c h, d h^2) of the standard basis'
    q = a + b tau + c tau^2 + d tau^3, so a standard point mapped that way has the same
    objective and rows (and a, b stay q(t_k), q'(t_k): the same bounds fix the start)."""
    N, T = 4, 1.0
    d_std = transcribe(block_ocp(T), N, "standard")
    std, scl = compile_nlp(d_std), compile_nlp(transcribe(block_ocp(T), N, "scaled"))
    lay = layout_of(d_std)
    x = std.x0 + 0.3 * np.random.default_rng(5).standard_normal(std.n)
    xs = x.copy()
    state = np.asarray(lay.state_idx)  # (N, 4, nq)
    h = T / N
    xs[state[:, 2, :]] *= h
    xs[state[:, 3, :]] *= h**2
    assert scl.f_raw(xs) == pytest.approx(std.f_raw(x), rel=1e-12)
    np.testing.assert_allclose(scl.g_raw(xs), std.g_raw(x), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(scl.lbx, std.lbx)
    np.testing.assert_array_equal(scl.ubx, std.ubx)
