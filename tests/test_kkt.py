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
