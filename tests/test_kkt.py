"""The verifier accepts known optima and rejects wrong points, independently of any solver."""

import numpy as np
import pytest

from robobench.kkt import Tolerances, verify
from robobench.problems import build_problem
from robobench.problems.classic import HS071_X, eq_qp_solution


def hs071_multipliers() -> tuple[np.ndarray, np.ndarray]:
    """Published HS071 multipliers (Ipopt tutorial), converted to L = f + lam'g + lam_x'x."""
    lam_g = np.array([-0.55229366, 0.16146856])
    lam_x = np.array([-1.08787121, 0.0, 0.0, 0.0])
    return lam_g, lam_x


def test_hs071_known_optimum_is_verified_with_returned_multipliers():
    nlp = build_problem("hs071")
    lam_g, lam_x = hs071_multipliers()
    v = verify(nlp, HS071_X, lam_g, lam_x, Tolerances(dual=1e-5))
    assert v.verified, v.reason
    assert v.stationarity_source == "returned"


def test_hs071_known_optimum_is_verified_with_least_squares_multipliers():
    nlp = build_problem("hs071")
    v = verify(nlp, HS071_X, tol=Tolerances(dual=1e-5))
    assert v.verified, v.reason
    assert v.stationarity_source == "lsq"
    np.testing.assert_allclose(v.lam_g, hs071_multipliers()[0], atol=1e-5)


def test_equality_qp_optimum_is_verified():
    nlp = build_problem("eq-qp")
    x, lam = eq_qp_solution()
    v = verify(nlp, x, lam, np.zeros(3))
    assert v.verified and v.stationarity < 1e-12 and v.inf_pr < 1e-12


@pytest.mark.parametrize("shift", [1e-3, 1e-1])
def test_wrong_points_are_rejected(shift):
    nlp = build_problem("hs071")
    lam_g, lam_x = hs071_multipliers()
    x = HS071_X + shift
    assert not verify(nlp, x, lam_g, lam_x).verified
    assert not verify(nlp, x).verified


def test_feasible_but_not_stationary_point_is_rejected():
    nlp = build_problem("eq-qp")
    x, _ = eq_qp_solution()
    # move along the null space of A: still feasible, no longer optimal
    from robobench.problems.classic import eq_qp_data

    _, _, A, _ = eq_qp_data()
    null = np.linalg.svd(A)[2][-1]
    v = verify(nlp, x + 0.1 * null)
    assert v.inf_pr < 1e-12 and not v.verified and "stationarity" in v.reason


def test_wrong_multiplier_signs_are_not_trusted():
    nlp = build_problem("rosenbrock-box")
    x = np.array([0.5, 0.25])
    grad = nlp.grad_raw(x)
    # at the upper bound x1 = 0.5 the bound multiplier must be positive: -grad[0] > 0
    good = verify(nlp, x, np.zeros(0), np.array([-grad[0], 0.0]))
    assert good.verified and good.stationarity_source == "returned"
    bad = verify(nlp, np.array([0.5, 0.25]), np.zeros(0), np.array([grad[0], 0.0]))
    assert bad.stationarity_source == "lsq" and bad.verified  # the point is still a KKT point
    assert bad.stationarity_returned > 1e-3


def test_non_finite_or_missing_points_are_rejected():
    nlp = build_problem("hs071")
    assert not verify(nlp, None).verified
    assert not verify(nlp, np.full(4, np.nan)).verified
    assert not verify(nlp, np.ones(3)).verified


def test_mpcc_residual_is_measured():
    nlp = build_problem("mpcc-toy")
    v = verify(nlp, np.array([1.0, 0.0]))
    assert v.mpcc_residual == 0.0 and v.verified, v.reason
    v = verify(nlp, np.array([0.5, 0.5]))
    assert v.mpcc_residual == pytest.approx(0.5) and not v.verified


# ---------------------------------------------------------------- adversarial points (issue 10)
# Each of these was verified by the verifier before issue 10; each must be rejected: first-order
# cases by `verified`, second-order cases by `second_order == "fail"` (so `solved` is false).

def _plain(name: str, f_of, n: int = 2, lbx=None, g_of=None, lbg=(), ubg=(), comp=None):
    import casadi as ca

    from robobench.nlp import INF, ProblemDef, compile_nlp

    x = ca.SX.sym("x", n)
    g = g_of(x) if g_of else ca.SX(0, 1)
    G, H = comp(x) if comp else (None, None)
    return compile_nlp(ProblemDef(
        name=name, family="classic", x=x, f=f_of(x), g=g, lbg=np.array(lbg, float),
        ubg=np.array(ubg, float), lbx=-INF * np.ones(n) if lbx is None else np.array(lbx),
        ubx=INF * np.ones(n), x0=np.ones(n), comp_G=G, comp_H=H))


def test_huge_multiplier_on_the_product_row_does_not_verify_a_non_stationary_point():
    """mpcc-toy at (0, 0): f = 2, not B-stationary; lam_x = (2, 2) has the wrong sign for the
    active lower bounds, and lam_g = 1e8 on the degenerate G*H row used to scale that away."""
    nlp = build_problem("mpcc-toy")
    for big in (1e6, 1e8, 1e12):
        v = verify(nlp, np.zeros(2), np.array([big]), np.array([2.0, 2.0]))
        assert not v.verified, (big, v.reason)
        assert "complementarity" in v.reason


def test_cancelling_multipliers_on_duplicated_rows_do_not_verify():
    """x0 + x1 = 1 twice; (0.5, 0.5) is feasible but not stationary for x0^2 + 2 x1: the
    multipliers (1e9, -1e9) cancel in J' lam and used to inflate the stationarity scale."""
    nlp = _plain("dup-rows", lambda x: x[0] ** 2 + 2 * x[1],
                 g_of=lambda x: __import__("casadi").vertcat(x[0] + x[1], x[0] + x[1]),
                 lbg=(1, 1), ubg=(1, 1))
    x = np.array([0.5, 0.5])
    v = verify(nlp, x, np.array([1e9, -1e9]), np.zeros(2))
    assert v.inf_pr < 1e-12 and not v.verified and "stationarity" in v.reason
    assert not verify(nlp, x).verified  # and no least-squares multiplier rescues it


def test_one_steep_gradient_entry_does_not_loosen_every_row():
    """f = 1e6 x0 + x1^2, x0 >= 0: at (0, 0.25) the x1 row is off by 0.5, which a gradient
    scale of 1e6 used to hide."""
    nlp = _plain("steep", lambda x: 1e6 * x[0] + x[1] ** 2, lbx=[0.0, -np.inf])
    v = verify(nlp, np.array([0.0, 0.25]))
    assert v.stationarity_source == "lsq" and not v.verified, v.reason
    assert verify(nlp, np.array([0.0, 0.0])).verified  # the true minimum still verifies


def test_complementarity_rows_are_judged_on_the_pairs():
    """G = H = 2.2e-4 satisfies the product row G*H = 5e-8 to 1e-6, but is no complementary
    point: the MPCC residual (2.2e-4) is part of `verified`."""
    nlp = build_problem("mpcc-toy")
    x = np.array([2.2e-4, 2.2e-4])
    lam_x = np.zeros(2)
    v = verify(nlp, x, np.zeros(1), lam_x)
    assert abs(nlp.g_raw(x)[0]) < 1e-7
    assert not v.verified and "MPCC residual" in v.reason
    assert v.mpcc_residual == pytest.approx(2.2e-4)


@pytest.mark.parametrize("name,f_of", [("maximum", lambda x: -x[0] ** 2 - x[1] ** 2),
                                       ("saddle", lambda x: x[0] ** 2 - x[1] ** 2)])
def test_stationary_points_that_are_not_minima_fail_second_order(name, f_of):
    nlp = _plain(name, f_of)
    v = verify(nlp, np.zeros(2))
    assert v.verified  # first-order conditions hold exactly ...
    assert v.second_order == "fail"  # ... but it is no minimum
    assert v.second_order_min_eig == pytest.approx(-2.0)


def test_strict_minimum_passes_second_order():
    nlp = _plain("strict-min", lambda x: x[0] ** 2 + 3 * x[1] ** 2 + x[0] * x[1])
    v = verify(nlp, np.zeros(2))
    assert v.verified and v.second_order == "pass"
    assert v.second_order_min_eig == pytest.approx(4 - np.sqrt(5), rel=1e-9)


def test_constrained_saddle_fails_and_constrained_minimum_passes():
    """On the circle x0^2 + x1^2 = 1, f = x1: (0, -1) is the minimum, (0, 1) the maximum; both
    are KKT points (lam = 0.5 and -0.5)."""
    import casadi as ca

    nlp = _plain("circle", lambda x: x[1], g_of=lambda x: ca.sumsqr(x), lbg=(1,), ubg=(1,))
    lo = verify(nlp, np.array([0.0, -1.0]), np.array([0.5]), np.zeros(2))
    hi = verify(nlp, np.array([0.0, 1.0]), np.array([-0.5]), np.zeros(2))
    assert lo.verified and lo.second_order == "pass"
    assert hi.verified and hi.second_order == "fail"


def test_biactive_mpcc_point_is_degenerate():
    """f = x0^2 + x1^2 - 3 x0 x1 on 0 <= x0 ⟂ x1 >= 0 at (0, 0): a local minimum on the MPCC
    (f = t^2 along each branch) while the NLP Hessian has negative curvature along (1, 1): the
    bounds are weakly active and the product row's multiplier is not unique."""
    nlp = _plain("biactive", lambda x: x[0] ** 2 + x[1] ** 2 - 3 * x[0] * x[1],
                 comp=lambda x: (x[0], x[1]))
    v = verify(nlp, np.zeros(2))
    assert v.verified and v.second_order == "degenerate", v.second_order_reason


def test_second_order_dense_and_sparse_paths_agree(monkeypatch):
    """The sparse path (inertia, and the value by shift-invert Lanczos) agrees with the dense
    path."""
    import robobench.second_order as second_order
    from robobench.second_order import second_order_test

    nlp = build_problem("cartpole-swingup:N=10")
    x = nlp.x0
    lam_g = np.random.default_rng(0).standard_normal(nlp.m)
    lam_x = np.zeros(nlp.n)
    gx, J = nlp.g_raw(x), nlp.jac_raw(x)
    dense = second_order_test(nlp, x, gx, J, lam_g, lam_x, Tolerances(), dense_max=10_000)
    sparse = second_order_test(nlp, x, gx, J, lam_g, lam_x, Tolerances(), dense_max=0)
    assert np.isfinite(dense.min_eig)
    assert sparse.min_eig == pytest.approx(dense.min_eig, rel=1e-5, abs=1e-6)
    assert sparse.verdict == dense.verdict
    # not positive definite: the counts give the verdict and the value is not computed
    # (Lanczos was the slow part of verification at degenerate contact points)
    x1, lam_big = x + 0.3, 10 * lam_g
    gx1, J1 = nlp.g_raw(x1), nlp.jac_raw(x1)
    dense1 = second_order_test(nlp, x1, gx1, J1, lam_big, lam_x, Tolerances(), dense_max=10_000)
    sparse1 = second_order_test(nlp, x1, gx1, J1, lam_big, lam_x, Tolerances(), dense_max=0)
    assert dense1.verdict == sparse1.verdict == "fail" and dense1.min_eig < -0.5
    assert np.isnan(sparse1.min_eig) and "2 reduced eigenvalue(s) < -" in sparse1.reason
    # above LANCZOS_MAX_N the verdict comes from inertia alone
    monkeypatch.setattr(second_order, "LANCZOS_MAX_N", 0)
    counted = second_order_test(nlp, x, gx, J, lam_g, lam_x, Tolerances(), dense_max=0)
    assert counted.verdict == dense.verdict and np.isnan(counted.min_eig)
    assert "inertia" in counted.reason


def test_second_order_above_the_cap_is_skipped_with_a_reason():
    from robobench.second_order import second_order_test

    nlp = _plain("strict-min", lambda x: x[0] ** 2 + x[1] ** 2)
    x = np.zeros(2)
    so = second_order_test(nlp, x, nlp.g_raw(x), nlp.jac_raw(x), np.zeros(0), np.zeros(2),
                           Tolerances(), max_n=1)
    assert so.verdict == "skipped" and "size cap" in so.reason


@pytest.mark.parametrize("path", ["dense", "sparse"])
def test_least_squares_multipliers_recover_a_real_solution(path, monkeypatch):
    """Ipopt's solution of a collocation problem verifies with least-squares multipliers alone
    (dense BVLS, or the sparse primal-dual active-set fit of large problems), and they match
    Ipopt's own."""
    import robobench.kkt as kkt
    from robobench.solvers import get_solver

    if path == "sparse":
        monkeypatch.setattr(kkt, "LSQ_DENSE_MAX_COLS", 0)
    nlp = build_problem("cartpole-swingup:N=25")
    res = get_solver("ipopt")().solve(nlp, nlp.x0, None, None, {})
    v = verify(nlp, res.x)
    assert v.verified and v.stationarity_source == "lsq", v.reason
    assert np.max(np.abs(v.lam_g - res.lam_g)) < 1e-4 * max(1.0, np.max(np.abs(res.lam_g)))


def test_kkt_point_of_a_transcription_that_is_no_mpcc_stationary_point_is_rejected():
    """The smoothed Fischer-Burmeister row of mpcc-toy has gradient (1, 1) at (0, 0), so (0, 0)
    (f = 2, f* = 1) is a KKT point of that NLP; it is no strongly stationary point of the MPCC
    (nor M-stationary: both sides would need multipliers of the wrong sign). Solvers do stop
    there: al, ipopt and alpaqa did in the mpcc-quick study."""
    nlp = build_problem("mpcc-toy", "fischer-burmeister")
    x = np.zeros(2)
    assert np.max(np.abs(nlp.g_raw(x))) < 1e-7  # feasible for the transcription
    v = verify(nlp, x)
    assert not v.verified and "not M-stationary" in v.reason and v.mpcc_stationarity == "not"
    assert v.stationarity < 1e-12 and v.mpcc_residual == 0.0  # a KKT point of the NLP
    good = verify(nlp, np.array([1.0, 0.0]))
    assert good.verified and good.mpcc_stationarity == "strong", good.reason


def test_m_stationary_minimum_that_is_not_strongly_stationary_verifies():
    """ralph1 (min 2x - y, x >= 0, 0 <= y ⟂ y - x >= 0): the solution (0, 0) is a global
    minimum where MPCC-LICQ fails; it is M- but not S-stationary, and must verify. (It is a
    KKT point of the Fischer-Burmeister transcription, whose row has gradient (-1, 2) there.)"""
    nlp = build_problem("mpcc-ralph1", "fischer-burmeister")
    v = verify(nlp, np.zeros(nlp.n))
    assert v.verified and v.mpcc_stationarity == "M", v.reason


@pytest.mark.parametrize("f_of,verdict", [(lambda x: -(x[0] - x[1]) ** 2 + x[2] ** 2, "fail"),
                                          (lambda x: (x[0] - x[1]) ** 2 + x[2] ** 2, "pass")])
def test_inertia_path_finds_saddles_and_minima(f_of, verdict, monkeypatch):
    """With x0 + x1 + x2 = 0 as the only constraint, the sparse inertia count sees the same
    curvature as the dense null space."""
    import casadi as ca

    import robobench.second_order as second_order
    from robobench.second_order import second_order_test

    monkeypatch.setattr(second_order, "LANCZOS_MAX_N", 0)
    nlp = _plain("three", f_of, n=3, g_of=lambda x: ca.sum1(x), lbg=(0,), ubg=(0,))
    x = np.zeros(3)
    args = (nlp, x, nlp.g_raw(x), nlp.jac_raw(x), np.zeros(1), np.zeros(3), Tolerances())
    dense = second_order_test(*args)
    sparse = second_order_test(*args, dense_max=0)
    assert dense.verdict == sparse.verdict == verdict, (dense.reason, sparse.reason)


def test_the_exact_fit_is_tried_only_where_it_could_change_the_verdict(monkeypatch):
    """The exact sign-constrained fit (minutes at n ~ 5 000) runs after the fast one fails at a
    primal-feasible point, and not at a primal-infeasible one, which fails whatever its
    multipliers."""
    import robobench.kkt as K
    from robobench.problems.classic import eq_qp_data

    calls: list[bool] = []
    real = K.lsq_multipliers

    def spy(*args, **kw):
        calls.append(bool(kw.get("exact", args[6] if len(args) > 6 else False)))
        return real(*args, **kw)

    monkeypatch.setattr(K, "lsq_multipliers", spy)
    nlp = build_problem("eq-qp")
    x, _ = eq_qp_solution()
    _, _, A, _ = eq_qp_data()
    null = np.linalg.svd(A)[2][-1]
    v = K.verify(nlp, x + 0.1 * null)  # feasible, not stationary: fast, then exact
    assert not v.verified and calls == [False, True]
    calls.clear()
    v = K.verify(nlp, x + 0.1 * null + 0.1 * A[0])  # infeasible too: the fast fit only
    assert not v.verified and "primal infeasibility" in v.reason and calls == [False]
