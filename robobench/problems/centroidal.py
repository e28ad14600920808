"""Centroidal dynamics of the floating-base HyQ coupled to its full kinematics.

The study's eq. 1.10: with c the centre of mass, L the angular momentum about it (world axes),
m the total mass and f_k the ground force at foot k (position r_k),

    m c'' = sum_k f_k - m g,        L' = sum_k (r_k - c) x f_k.

These are the six unactuated rows of the multibody dynamics (the rate of the centroidal
momentum h_G = A_G(q) q' equals the external wrench about the CoM; gravity has no moment there),
so with unbounded joint torques a motion that satisfies them is dynamically feasible for the
whole robot. The robot is ``hyq-float`` (robots.py): q = [base x, y, z, yaw, pitch, roll, 12
joints], R = Rz Ry Rx, every coordinate a vector space so that v = q'. Orientation by these ZYX
Euler angles, singular only at pitch = +-pi/2; the model's limits (yaw +-pi/2, pitch and roll
+-pi/4) keep every posture far from it.

Transcription into the second-order collocation scheme (collocation.py knows only q'' = F(q, q',
u)): the state is z = [q (18), c (3), k (3)] with k' = L / m, and the control u = [q'' (18),
f (12)], forces in units of the robot's weight m g::

    q'' = a,   c'' = g (sum_k f_k - e_z),   k'' = g sum_k (r_k(q) - c) x f_k

plus the coupling rows at every collocation point (:meth:`CentroidalModel.coupling`)::

    com(q) - c = 0,   h_lin(q, q') / m - c' = 0,   h_ang(q, q') / m - k' = 0

with h_G = (h_lin, h_ang) = ``Robot.centroidal_momentum`` (tested against Pinocchio's
computeCentroidalMomentum). This is the centroidal-plus-full-kinematics model of Dai, Valenzuela
and Tedrake (Humanoids 2014) with the momentum integrated by the collocation polynomials. k is
defined up to a constant (fixed by k(0) = 0). Dividing by m and using body weights puts every
row at O(1).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robobench.problems.robots import Robot, load_robot

#: gravity (m/s^2), Pinocchio's default model.gravity
GRAVITY = 9.81
#: robot of the centroidal model
ROBOT = "hyq-float"
#: sizes: configuration, augmented state (q, c, k), controls (q'', forces)
NQ = 18
NZ = NQ + 6
NF = 12
NU = NQ + NF


@dataclass(eq=False)
class CentroidalModel:
    """CasADi Functions of the centroidal model of one robot (built once, see :func:`model`).

    ``feet(q)``: 3 x 4 foot positions (LF, RF, LH, RH); ``feet_vel(q, v)``: their velocities;
    ``com(q)``; ``hg(q, v)``: centroidal momentum (linear, angular about the CoM).
    """

    robot: Robot
    feet: ca.Function
    feet_vel: ca.Function
    com: ca.Function
    hg: ca.Function

    @property
    def mass(self) -> float:
        return self.robot.mass

    def dynamics(self, z: Any, zd: Any, u: Any, feet: Any = None) -> Any:
        """z'' of the augmented state (module docstring), SX in, SX out; ``feet`` = the foot
        positions at z when the caller already has them."""
        q, c = z[:NQ], z[NQ:NQ + 3]
        a, f = u[:NQ], ca.reshape(u[NQ:], 3, 4)
        r = self.feet(q) if feet is None else feet
        lin = GRAVITY * (ca.sum2(f) - ca.DM([0.0, 0.0, 1.0]))
        ang = ca.SX.zeros(3, 1)
        for k in range(4):
            ang = ang + ca.cross(r[:, k] - c, f[:, k])
        return ca.vertcat(a, lin, GRAVITY * ang)

    def coupling(self, z: Any, zd: Any) -> Any:
        """The 9 rows tying (c, k) to the kinematics: zero on a consistent state."""
        q, c, qd, cd, kd = z[:NQ], z[NQ:NQ + 3], zd[:NQ], zd[NQ:NQ + 3], zd[NQ + 3:]
        h = self.hg(q, qd)
        return ca.vertcat(self.com(q) - c, h[:3] / self.mass - cd, h[3:] / self.mass - kd)

    def wrench(self, q: Any, f: Any) -> Any:
        """Numeric or symbolic (sum f - m g e_z, sum (r_k - c) x f_k) for forces f (3 x 4, in
        newtons): the rate of the centroidal momentum they produce."""
        f = ca.reshape(f, 3, 4)
        r, c = self.feet(q), self.com(q)
        ang = sum((ca.cross(r[:, k] - c, f[:, k]) for k in range(4)), ca.DM.zeros(3, 1))
        return ca.vertcat(ca.sum2(f) - ca.DM([0.0, 0.0, self.mass * GRAVITY]), ang)

    def momentum_rate(self) -> ca.Function:
        """(q, v, a) -> d/dt h_G, by forward differentiation of the symbolic momentum."""
        q = ca.SX.sym("q", NQ)
        v = ca.SX.sym("v", NQ)
        a = ca.SX.sym("a", NQ)
        h = self.hg(q, v)
        dh = ca.jtimes(h, q, v) + ca.jtimes(h, v, a)
        return ca.Function("hyq_dhg", [q, v, a], [dh])


def limb_split_momentum(robot: Robot) -> tuple[ca.Function, ca.Function]:
    """(q -> com, (q, v) -> h_G) written in the base frame, limb by limb.

    The same quantities as ``Robot.com`` and ``Robot.centroidal_momentum`` (tested against
    Pinocchio), a fraction of the expression size: in the base frame each body's centre
    rho_i, orientation R_i and relative velocities depend on its own leg's 3 joints only, and
    the base motion enters once. With p_b, R_b the base pose, omega the base angular velocity
    in base axes (from the ZYX rates) and rho_c = sum m_i rho_i / m::

        com   = p_b + R_b rho_c
        h_lin = m (p_b' + R_b (omega x rho_c + rho_c'))
        h_ang = R_b sum_i [m_i (rho_i - rho_c) x (omega x (rho_i - rho_c) + rho_i')
                           + R_i I_i R_i^T (omega + omega_i)]

    (omega_i: body i's angular velocity relative to the base, in base axes; the rho_c' term of
    the relative velocities cancels in the sum). Half the instructions of the world-frame
    version, and a tenth of its Lagrangian Hessian at a collocation point.
    """
    from robobench.problems.robots import forward_kinematics

    model = robot.model
    root = model.joints[1]
    if root.shortname() != "JointModelComposite" or root.nq != 6:
        raise ValueError(f"{robot.name}: the limb-split momentum needs a translation + ZYX base")
    qs, poses = forward_kinematics(model)
    q = ca.SX.sym("q", robot.nq)
    v = ca.SX.sym("v", robot.nq)
    qj = ca.vertcat(ca.DM.zeros(6, 1), q[6:])  # base at the origin: poses in base axes
    rel = ca.Function("rel", [qs], [ca.horzcat(*[ca.horzcat(R, p) for R, p in poses])])(qj)
    bodies = []
    for i in range(1, model.njoints):
        Y = model.inertias[i]
        if Y.mass == 0.0:
            continue
        R, p = rel[:, 4 * i:4 * i + 3], rel[:, 4 * i + 3]
        bodies.append((Y, R, p + ca.mtimes(R, ca.DM(np.asarray(Y.lever)))))
    m = sum(Y.mass for Y, _, _ in bodies)
    rho_c = sum((Y.mass * r for Y, _, r in bodies), ca.SX.zeros(3, 1)) / m
    yaw, pitch, roll = q[3], q[4], q[5]
    Rz = ca.vertcat(ca.horzcat(ca.cos(yaw), -ca.sin(yaw), 0), ca.horzcat(ca.sin(yaw),
                    ca.cos(yaw), 0), ca.horzcat(0, 0, 1))
    Ry = ca.vertcat(ca.horzcat(ca.cos(pitch), 0, ca.sin(pitch)), ca.horzcat(0, 1, 0),
                    ca.horzcat(-ca.sin(pitch), 0, ca.cos(pitch)))
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca.cos(roll), -ca.sin(roll)),
                    ca.horzcat(0, ca.sin(roll), ca.cos(roll)))
    Rb = ca.mtimes(ca.mtimes(Rz, Ry), Rx)
    # omega in base axes for R = Rz(yaw) Ry(pitch) Rx(roll): Rx' Ry' e_z yaw' + Rx' e_y pitch'
    # + e_x roll'
    omega = (ca.mtimes(ca.mtimes(Rx.T, Ry.T), ca.DM([0, 0, 1])) * v[3]
             + ca.mtimes(Rx.T, ca.DM([0, 1, 0])) * v[4] + ca.DM([1, 0, 0]) * v[5])
    # sum_i m_i e_i x (omega x e_i) = I_c omega with the parallel-axis theorem, and
    # sum_i m_i e_i x rho_i' = sum_i m_i rho_i x rho_i' - m rho_c x rho_c': per-body terms
    # about the base origin (one leg's joints each), one coupling through rho_c
    inertia = ca.SX.zeros(3, 3)
    spin = ca.SX.zeros(3, 1)
    for Y, R, r in bodies:
        rd = ca.jtimes(r, q, v)
        Rd = ca.reshape(ca.jtimes(ca.reshape(R, 9, 1), q, v), 3, 3)
        W = ca.mtimes(Rd, R.T)
        om_i = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        Ib = ca.mtimes(ca.mtimes(R, ca.DM(np.asarray(Y.inertia))), R.T)
        inertia = inertia + Y.mass * (ca.dot(r, r) * ca.SX.eye(3) - ca.mtimes(r, r.T)) + Ib
        spin = spin + Y.mass * ca.cross(r, rd) + ca.mtimes(Ib, om_i)
    rho_cd = ca.jtimes(rho_c, q, v)
    inertia = inertia - m * (ca.dot(rho_c, rho_c) * ca.SX.eye(3) - ca.mtimes(rho_c, rho_c.T))
    ang = ca.mtimes(inertia, omega) + spin - m * ca.cross(rho_c, rho_cd)
    lin = m * (v[:3] + ca.mtimes(Rb, ca.cross(omega, rho_c) + rho_cd))
    com = ca.Function("hyq_com_split", [q], [q[:3] + ca.mtimes(Rb, rho_c)])
    hg = ca.Function("hyq_hg_split", [q, v], [ca.vertcat(lin, ca.mtimes(Rb, ang))])
    return com, hg


@functools.lru_cache(maxsize=1)
def model() -> CentroidalModel:
    """The centroidal model of ``hyq-float`` (cached per process)."""
    robot = load_robot(ROBOT)
    if robot.nq != NQ:
        raise ValueError(f"{ROBOT} has nq = {robot.nq}, the centroidal model expects {NQ}")
    q = ca.SX.sym("q", NQ)
    v = ca.SX.sym("v", NQ)
    P = ca.horzcat(*[robot.frame_position(foot)(q) for foot in robot.feet])
    feet = ca.Function("hyq_feet", [q], [P])
    feet_vel = ca.Function("hyq_feet_vel", [q, v], [ca.jtimes(P, q, v)])
    com, hg = limb_split_momentum(robot)
    return CentroidalModel(robot=robot, feet=feet, feet_vel=feet_vel, com=com, hg=hg)


def standing_state(robot: Robot | None = None) -> np.ndarray:
    """z at the reference posture, at rest: [q_ref, com(q_ref), 0]."""
    m = model()
    q = np.asarray(m.robot.q_ref if robot is None else robot.q_ref, float)
    return np.concatenate([q, np.asarray(m.com(q)).ravel(), np.zeros(3)])


__all__ = ["GRAVITY", "NF", "NQ", "NU", "NZ", "CentroidalModel", "model", "standing_state"]
