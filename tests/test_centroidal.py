"""The centroidal model of hyq-float against Pinocchio (robobench/problems/centroidal.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robobench.problems import centroidal


@pytest.fixture(scope="module")
def cm() -> centroidal.CentroidalModel:
    return centroidal.model()


def _state(cm: centroidal.CentroidalModel, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    r = cm.robot
    q = r.random_configuration(seed, margin=0.2)
    v = rng.normal(size=r.nq)
    a = rng.normal(size=r.nq)
    return q, v, a


@pytest.mark.parametrize("seed", range(5))
def test_momentum_rate_matches_pinocchio(cm: centroidal.CentroidalModel, seed: int) -> None:
    """d/dt h_G(q, q') against pinocchio.computeCentroidalMomentumTimeVariation."""
    q, v, a = _state(cm, seed)
    model = cm.robot.model
    data = model.createData()
    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    ours = np.asarray(cm.momentum_rate()(q, v, a)).ravel()
    np.testing.assert_allclose(ours, np.asarray(data.dhg), atol=1e-9, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(cm.hg(q, v)).ravel(),
                               pin.computeCentroidalMomentum(model, data, q, v).np, atol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_wrench_is_the_momentum_rate_of_the_full_dynamics(cm: centroidal.CentroidalModel,
                                                          seed: int) -> None:
    """Foot forces, joint accelerations; the base acceleration from the 6 unactuated rows of
    M a + b = J' f (Pinocchio's crba/nle): then dh_G/dt = sum f - m g, sum (r - c) x f."""
    q, v, a = _state(cm, seed)
    rng = np.random.default_rng(100 + seed)
    F = rng.normal(size=(3, 4)) * 200.0
    model = cm.robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = pin.nle(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    tau = np.zeros(model.nv)
    for k, foot in enumerate(cm.robot.feet):
        J = pin.getFrameJacobian(model, data, model.getFrameId(foot),
                                 pin.LOCAL_WORLD_ALIGNED)[:3]
        tau += J.T @ F[:, k]
    rhs = tau[:6] - b[:6] - M[:6, 6:] @ a[6:]
    a[:6] = np.linalg.solve(M[:6, :6], rhs)
    dh = np.asarray(cm.momentum_rate()(q, v, a)).ravel()
    w = np.asarray(cm.wrench(q, F.T.reshape(-1))).ravel()
    np.testing.assert_allclose(dh, w, atol=1e-7 * np.abs(w).max())


def test_dynamics_and_coupling_at_rest(cm: centroidal.CentroidalModel) -> None:
    """Standing still with a quarter of the weight per foot: c'' = 0; the coupling rows vanish;
    k'' is the moment of the forces about the CoM (nonzero unless the CoM is centred)."""
    import casadi as ca

    z = centroidal.standing_state()
    zd = np.zeros(centroidal.NZ)
    u = np.concatenate([np.zeros(centroidal.NQ), np.tile([0.0, 0.0, 0.25], 4)])
    zdd = np.asarray(ca.Function("f", [], [cm.dynamics(ca.DM(z), ca.DM(zd), ca.DM(u))])()["o0"])
    np.testing.assert_allclose(zdd.ravel()[:21], 0.0, atol=1e-12)
    rows = np.asarray(ca.evalf(cm.coupling(ca.DM(z), ca.DM(zd)))).ravel()
    np.testing.assert_allclose(rows, 0.0, atol=1e-12)
    z[centroidal.NQ] += 0.01  # a CoM state off the kinematic CoM
    rows = np.asarray(ca.evalf(cm.coupling(ca.DM(z), ca.DM(zd)))).ravel()
    assert abs(rows[0] + 0.01) < 1e-12
