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

    def dynamics(self, z: Any, zd: Any, u: Any) -> Any:
        """z'' of the augmented state (module docstring), SX in, SX out."""
        q, c = z[:NQ], z[NQ:NQ + 3]
        a, f = u[:NQ], ca.reshape(u[NQ:], 3, 4)
        r = self.feet(q)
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
    return CentroidalModel(robot=robot, feet=feet, feet_vel=feet_vel, com=robot.com(),
                           hg=robot.centroidal_momentum())


def standing_state(robot: Robot | None = None) -> np.ndarray:
    """z at the reference posture, at rest: [q_ref, com(q_ref), 0]."""
    m = model()
    q = np.asarray(m.robot.q_ref if robot is None else robot.q_ref, float)
    return np.concatenate([q, np.asarray(m.com(q)).ravel(), np.zeros(3)])


__all__ = ["GRAVITY", "NF", "NQ", "NU", "NZ", "CentroidalModel", "model", "standing_state"]
