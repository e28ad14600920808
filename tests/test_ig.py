"""The inverse-geometry problems: derivatives, constraint values against Pinocchio, reachable
targets (IPOPT through CasADi finds verified solutions), parameters and disturbances."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from robobench.nlp import NLP, finite_difference_check
from robobench.problems import build_problem
from robobench.problems.robots import load_robot

try:
    from robobench.kkt import verify
except ImportError:  # kkt.py is written in parallel; the primal check below still runs
    verify = None

IDS = ["arm-ig:robot=lwr4", "arm-ig:robot=panda", "quadruped-ig"]


def _pin_positions(robot_name: str, frames: list[str], q: np.ndarray) -> dict[str, np.ndarray]:
    robot = load_robot(robot_name)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {f: data.oMf[robot.model.getFrameId(f)].translation.copy() for f in frames}


def _ipopt(nlp: NLP, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """CasADi's own IPOPT on the NLP's symbolic pieces, with the parameter vector nlp.p."""
    assert nlp.sym_p.numel() == nlp.p.size
    solver = ca.nlpsol("s", "ipopt", {"x": nlp.sym_x, "p": nlp.sym_p, "f": nlp.sym_f,
                                      "g": nlp.sym_g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10,
                        "ipopt.sb": "yes"})
    sol = solver(x0=x0, p=nlp.p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    out = [np.asarray(sol[k], dtype=float).ravel() for k in ("x", "lam_g", "lam_x")]
    return out[0], out[1], out[2], solver.stats()["return_status"]


def _check_solution(nlp: NLP, x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray) -> None:
    assert np.max(np.abs(nlp.g_raw(x) - nlp.lbg)) < 1e-8
    assert np.all(x >= nlp.lbx - 1e-8) and np.all(x <= nlp.ubx + 1e-8)
    if verify is not None:
        v = verify(nlp, x, lam_g, lam_x)
        assert v.verified, v


@pytest.mark.parametrize("pid", IDS)
def test_derivatives_match_finite_differences(pid: str) -> None:
    nlp = build_problem(pid)
    for seed in range(3):
        errs = finite_difference_check(nlp, nlp.random_start(seed), rng_seed=seed)
        assert max(errs.values()) < 1e-5, errs


@pytest.mark.parametrize("robot", ["lwr4", "panda"])
def test_arm_constraints_against_pinocchio(robot: str) -> None:
    nlp = build_problem(f"arm-ig:robot={robot}")
    info = nlp.definition.info
    r = load_robot(robot)
    p_star = np.array(info["target"])
    q_target = np.array(info["q_target"])
    assert np.all(q_target > r.lower) and np.all(q_target < r.upper)
    # the target is the tool position at q_target, so g vanishes there
    np.testing.assert_allclose(nlp.g_raw(q_target), 0.0, atol=1e-12)
    np.testing.assert_allclose(p_star, _pin_positions(robot, [r.end_effector], q_target)
                               [r.end_effector], atol=1e-10)
    for seed in range(3):
        q = nlp.random_start(seed)
        tool = _pin_positions(robot, [r.end_effector], q)[r.end_effector]
        np.testing.assert_allclose(nlp.g_raw(q), tool - p_star, atol=1e-10)
    # cost: squared distance to the reference posture, held in p
    np.testing.assert_allclose(nlp.p[:-1], r.q_ref)
    q = nlp.random_start(7)
    assert nlp.f_raw(q) == pytest.approx(float(np.sum((q - r.q_ref) ** 2)), rel=1e-13)
    np.testing.assert_allclose(nlp.x0, r.q_ref)
    assert nlp.meta.n == 7 and nlp.meta.n_eq == 3 and nlp.meta.robot == robot


def test_quadruped_constraints_against_pinocchio() -> None:
    nlp = build_problem("quadruped-ig")
    info = nlp.definition.info
    r = load_robot("hyq")
    assert info["feet"] == list(r.feet)
    y_target = np.array(info["y_target"])
    p_star = np.array(info["target"])
    # y_target satisfies every constraint: it is the FK-consistent target configuration
    np.testing.assert_allclose(nlp.g_raw(y_target), 0.0, atol=1e-12)
    assert np.all(y_target >= r.lower) and np.all(y_target <= r.upper)
    feet_ref = _pin_positions("hyq", list(r.feet), r.q_ref)
    step = np.linalg.norm(p_star - feet_ref["lf_foot"])
    assert 0.05 <= step <= 0.15 and p_star[2] >= 0.05
    # at the reference posture only the LF target rows are violated
    g_ref = nlp.g_raw(r.q_ref)
    np.testing.assert_allclose(g_ref[:3], feet_ref["lf_foot"] - p_star, atol=1e-10)
    np.testing.assert_allclose(g_ref[3:], 0.0, atol=1e-10)
    for seed in range(3):
        y = nlp.random_start(seed)
        feet = _pin_positions("hyq", list(r.feet), y)
        expected = np.concatenate([feet["lf_foot"] - p_star, [feet["rf_foot"][2]],
                                   [feet["lh_foot"][2]], feet["rh_foot"] - feet_ref["rh_foot"]])
        np.testing.assert_allclose(nlp.g_raw(y), expected, atol=1e-10)
        assert np.all(y >= nlp.lbx) and np.all(y <= nlp.ubx)
    blocks = nlp.definition.var_blocks
    np.testing.assert_array_equal(blocks["base"], [0, 1, 2])
    np.testing.assert_array_equal(blocks["joints"], np.arange(3, 15))
    assert nlp.meta.n == 15 and nlp.meta.n_eq == 8 and nlp.meta.robot == "hyq"


@pytest.mark.parametrize("pid", IDS + ["arm-ig:robot=lwr4,target=3",
                                       "arm-ig:robot=panda,target=4", "quadruped-ig:target=5"])
def test_ipopt_solves_from_the_reference(pid: str) -> None:
    nlp = build_problem(pid)
    x, lam_g, lam_x, status = _ipopt(nlp, nlp.x0)
    assert status == "Solve_Succeeded"
    _check_solution(nlp, x, lam_g, lam_x)


@pytest.mark.parametrize("target", range(1, 6))
def test_quadruped_targets_are_reachable(target: int) -> None:
    nlp = build_problem(f"quadruped-ig:target={target}")
    x, lam_g, lam_x, status = _ipopt(nlp, nlp.x0)
    assert status == "Solve_Succeeded"
    _check_solution(nlp, x, lam_g, lam_x)


def test_disturbed_reference_is_still_solved() -> None:
    nlp = build_problem("arm-ig")
    x0, *_ = _ipopt(nlp, nlp.x0)
    other = nlp.disturb(0.05, seed=1)
    scale = nlp.definition.disturb_scale
    assert scale == pytest.approx(np.linalg.norm(nlp.ubx - nlp.lbx))
    assert np.linalg.norm(other.p[:-1] - nlp.p[:-1]) == pytest.approx(0.05 * scale)
    x, lam_g, lam_x, status = _ipopt(other, x0)  # warm start from the undisturbed solution
    assert status == "Solve_Succeeded"
    _check_solution(other, x, lam_g, lam_x)
    assert other.f_raw(x) != pytest.approx(nlp.f_raw(x0))


def test_targets_depend_on_the_seed_only() -> None:
    a = build_problem("arm-ig:robot=panda,target=2").definition.info["target"]
    b = build_problem("arm-ig:target=2,robot=panda").definition.info["target"]
    c = build_problem("arm-ig:robot=panda,target=3").definition.info["target"]
    assert a == b and a != c
    d = build_problem("quadruped-ig:target=0").definition.info["target"]
    assert d == build_problem("quadruped-ig").definition.info["target"]


def test_random_starts_fill_the_joint_box() -> None:
    nlp = build_problem("quadruped-ig")
    xs = np.array([nlp.random_start(s) for s in range(50)])
    assert np.all(xs >= nlp.lbx) and np.all(xs <= nlp.ubx)
    r = load_robot("hyq")
    np.testing.assert_allclose(nlp.lbx, r.lower)
    np.testing.assert_allclose(nlp.ubx, r.upper)
