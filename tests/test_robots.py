"""CasADi kinematics of the robot models against Pinocchio's numeric algorithms.

The problems differentiate our own forward kinematics (this Pinocchio has no CasADi bindings),
so positions, rotations, centre of mass and their Jacobians must agree with Pinocchio to 1e-10
at random configurations within the limits.
"""

from __future__ import annotations

import importlib.metadata

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from robobench.problems import robots
from robobench.problems.robots import ROBOTS, RobotDataMissing, load_robot

TOL = 1e-10
N_CONFIGS = 5


def _configs(robot: robots.Robot, n: int = N_CONFIGS) -> list[np.ndarray]:
    rng = np.random.default_rng(12345)
    return [robot.lower + (robot.upper - robot.lower) * rng.random(robot.nq) for _ in range(n)]


def _checked_frames(robot: robots.Robot) -> list[str]:
    """Tool or feet, plus every body frame (links, hips, thighs, shanks)."""
    bodies = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
    return list(robot._tips()) + [b for b in bodies if b not in robot._tips()]


@pytest.mark.parametrize("name", ROBOTS)
def test_frames_match_pinocchio(name: str) -> None:
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    frames = _checked_frames(robot)
    assert len(frames) >= 5
    pos = {f: robot.frame_position(f) for f in frames}
    rot = {f: robot.frame_rotation(f) for f in frames}
    for q in _configs(robot):
        pin.framesForwardKinematics(model, data, q)
        for f in frames:
            oMf = data.oMf[model.getFrameId(f)]
            np.testing.assert_allclose(np.asarray(pos[f](q)).ravel(), oMf.translation,
                                       atol=TOL, rtol=0, err_msg=f"{name} {f} position")
            np.testing.assert_allclose(np.asarray(rot[f](q)), oMf.rotation, atol=TOL, rtol=0,
                                       err_msg=f"{name} {f} rotation")


@pytest.mark.parametrize("name", ROBOTS)
def test_frame_jacobians_match_pinocchio(name: str) -> None:
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    bodies = [f for f in _checked_frames(robot) if f not in robot._tips()]
    frames = list(robot._tips()) + bodies[2::3]  # tips and a spread of other frames
    q_sym = ca.SX.sym("q", robot.nq)
    jac = {f: ca.Function("J", [q_sym], [ca.jacobian(robot.frame_position(f)(q_sym), q_sym)])
           for f in frames}
    for q in _configs(robot):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in frames:
            J = pin.getFrameJacobian(model, data, model.getFrameId(f),
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            J2 = pin.computeFrameJacobian(model, data, q, model.getFrameId(f),
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_allclose(J, J2, atol=1e-12)
            np.testing.assert_allclose(np.asarray(jac[f](q)), J2, atol=TOL, rtol=0,
                                       err_msg=f"{name} {f} Jacobian")


@pytest.mark.parametrize("name", ROBOTS)
def test_com_and_its_jacobian_match_pinocchio(name: str) -> None:
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    q_sym = ca.SX.sym("q", robot.nq)
    com = robot.com()
    jcom = ca.Function("Jc", [q_sym], [ca.jacobian(com(q_sym), q_sym)])
    assert robot.mass == pytest.approx(pin.computeTotalMass(model))
    for q in _configs(robot):
        c = np.asarray(com(q)).ravel()
        np.testing.assert_allclose(c, pin.centerOfMass(model, data, q), atol=TOL, rtol=0)
        np.testing.assert_allclose(np.asarray(jcom(q)), pin.jacobianCenterOfMass(model, data, q),
                                   atol=TOL, rtol=0)


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_positions_and_segments(name: str) -> None:
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    pts_fun = robot.joint_positions()
    tips = robot._tips()
    for q in _configs(robot, 2):
        pin.framesForwardKinematics(model, data, q)
        pts = np.asarray(pts_fun(q))
        assert pts.shape == (3, model.njoints + len(tips))
        for i in range(model.njoints):
            np.testing.assert_allclose(pts[:, i], data.oMi[i].translation, atol=TOL, rtol=0)
        for k, t in enumerate(tips):
            np.testing.assert_allclose(pts[:, model.njoints + k],
                                       data.oMf[model.getFrameId(t)].translation, atol=TOL)
    segs = robot.stick_segments()
    assert all(0 <= a < b < pts.shape[1] for a, b in segs)


def test_model_shapes_and_references() -> None:
    lwr, panda, hyq = (load_robot(n) for n in ("lwr4", "panda", "hyq"))
    assert (lwr.nq, panda.nq, hyq.nq) == (7, 7, 15)
    assert lwr.end_effector == "lwr_ee" and panda.end_effector == "panda_hand_tcp"
    assert hyq.end_effector == "" and hyq.feet == ("lf_foot", "rf_foot", "lh_foot", "rh_foot")
    assert lwr.feet == () == panda.feet
    assert load_robot("panda") is panda  # cached
    # panda: the SRDF 'default' posture, fingers locked
    np.testing.assert_allclose(panda.q_ref, [0, -0.785398, 0, -2.35619, 0, 1.5707, 0.785398])
    assert [panda.model.names[j] for j in range(1, 8)] == [f"panda_joint{i}" for i in range(1, 8)]
    # hyq: translation base, 'standing' joints, feet on the ground
    assert hyq.model.joints[1].shortname() == "JointModelTranslation"
    np.testing.assert_allclose(hyq.q_ref[3:6], [-0.2, 0.75, -1.5])
    feet_z = [float(hyq.frame_position(f)(hyq.q_ref)[2]) for f in hyq.feet]
    np.testing.assert_allclose(feet_z, 0.0, atol=1e-12)
    assert hyq.q_ref[2] == pytest.approx(0.5775, abs=1e-4)
    np.testing.assert_allclose(hyq.lower[:3], [-0.5, -0.5, 0.2])
    np.testing.assert_allclose(hyq.upper[:3], [0.5, 0.5, 1.0])
    for r in (lwr, panda, hyq):
        assert np.all(np.isfinite(r.lower)) and np.all(np.isfinite(r.upper))
        assert np.all(r.lower <= r.q_ref) and np.all(r.q_ref <= r.upper)
        assert not r.q_ref.flags.writeable


def test_lwr4_geometry_follows_the_dh_table() -> None:
    lwr = load_robot("lwr4")
    deg = np.pi / 180
    np.testing.assert_allclose(lwr.upper, np.array([170, 120, 170, 120, 170, 120, 170]) * deg)
    np.testing.assert_allclose(lwr.lower, -lwr.upper)
    tool = lwr.frame_position("lwr_ee")
    np.testing.assert_allclose(np.asarray(tool(np.zeros(7))).ravel(),
                               [0, 0, 0.3105 + 0.4 + 0.39 + 0.078], atol=1e-14)
    # shoulder (J2), elbow (J4) and wrist (J6) at the DH heights in the stretched posture
    pts = np.asarray(lwr.joint_positions()(np.zeros(7)))
    np.testing.assert_allclose(pts[2, [2, 4, 6]], [0.3105, 0.7105, 1.1005], atol=1e-14)
    # bending J2 by 90 deg swings the rest of the arm horizontally, about the shoulder
    q = np.zeros(7)
    q[1] = -np.pi / 2
    p = np.asarray(tool(q)).ravel()
    np.testing.assert_allclose(p, [0.4 + 0.39 + 0.078, 0, 0.3105], atol=1e-12)
    assert lwr.mass == pytest.approx(17.5)


def test_unsupported_joint_type_is_refused() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(NotImplementedError, match="Spherical"):
        robots.forward_kinematics(model)


def test_unknown_names_give_clear_errors() -> None:
    with pytest.raises(ValueError, match="unknown robot"):
        load_robot("atlas")
    with pytest.raises(ValueError, match="no frame 'hand'"):
        load_robot("lwr4").frame_position("hand")


def test_missing_example_robot_data(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(RobotDataMissing, match="no file robots/nope/robot.urdf"):
        robots.example_robot_data_file("nope/robot.urdf")

    def missing(name: str) -> None:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(robots.importlib.metadata, "distribution", missing)
    with pytest.raises(RobotDataMissing, match="pip install example-robot-data"):
        robots.example_robot_data_file("panda_description/urdf/panda.urdf")


@pytest.mark.parametrize("name", ROBOTS)
def test_centroidal_momentum_matches_pinocchio(name: str) -> None:
    """h_G(q, q̇) against pinocchio.computeCentroidalMomentum at random states (v = q̇ for every
    model here), linear and angular parts."""
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    hg = robot.centroidal_momentum()
    rng = np.random.default_rng(7)
    for q in _configs(robot):
        v = rng.standard_normal(robot.nq)
        ref = pin.computeCentroidalMomentum(model, data, q, v)
        out = np.asarray(hg(q, v)).ravel()
        np.testing.assert_allclose(out[:3], ref.linear, atol=1e-9, rtol=0)
        np.testing.assert_allclose(out[3:], ref.angular, atol=1e-9, rtol=0)


def test_hyq_float_reference_and_base_joint() -> None:
    """hyq-float: composite base (translation, ZYX angles), level trunk, feet on the ground, and
    its leg joints and base position equal to hyq's."""
    hyq, fl = load_robot("hyq"), load_robot("hyq-float")
    assert fl.nq == 18 and fl.model.nv == 18
    assert [j.shortname() for j in fl.model.joints[1].extract().joints] == [
        "JointModelTranslation", "JointModelSphericalZYX"]
    np.testing.assert_allclose(fl.q_ref[:3], hyq.q_ref[:3], atol=1e-12)
    np.testing.assert_allclose(fl.q_ref[3:6], 0.0)
    np.testing.assert_allclose(fl.q_ref[6:], hyq.q_ref[3:], atol=1e-12)
    np.testing.assert_allclose(fl.upper[3:6], [np.pi / 2, np.pi / 4, np.pi / 4])
    for f in fl.feet:
        assert abs(float(fl.frame_position(f)(fl.q_ref)[2])) < 1e-9
    # a yaw of pi/2 turns the trunk's x axis onto the world's y axis
    q = fl.q_ref.copy()
    q[3] = np.pi / 2
    np.testing.assert_allclose(np.asarray(fl.frame_rotation("trunk")(q))[:, 0], [0, 1, 0],
                               atol=1e-12)
