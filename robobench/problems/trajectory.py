"""Trajectory problems (family ``traj``), transcribed by :mod:`robobench.problems.collocation`.

- ``block-1d``: min ∫u² moving a unit mass from x = 0 to 1 in T, rest to rest, q̈ = u.
  Analytic optimum u = 6/T² - 12 t/T³, J* = 12/T³; the cubic state makes the collocation
  reproduce it exactly for every N >= 1 (the optimal q̈ is linear, inside the discrete space).
- ``cartpole-swingup``: Matthew Kelly's cart-pole swing-up ("An introduction to trajectory
  optimization", SIAM Review 2017): cart 1 kg, pole 0.3 kg, l = 0.5 m, g = 9.81, T = 2 s,
  |u| <= 20 N, |x| <= 2 m, from hanging at rest at x = 0 to upright at rest at x = 1, min ∫u².
  Start: Kelly's linear interpolation between the boundary states.
- ``arm-reach``: a 7-DoF arm (lwr4 or panda), kinematic model q̈ = u, from the reference posture
  at rest to an end-effector target at T, min ∫ K_U ||u||² + K_Q ||q - q_ref||².
- ``arm-two-walls`` (the study's Motion 1): the lwr4 end effector touches wall 1 at T/2 and wall 2
  at T with a prescribed normal force, contact as complementarity at every point.
- ``arm-pick-place`` (the study's Motion 2): the end effector is on a table at 0 and at T (force
  prescribed), lifts in between (a lift term -K_LIFT ∫ p_z in the cost), places at a target.

Every number of the geometry is documented in docs/collocation.md. The contact problems start
from the study's guess: the robot held at its start posture (a = q_start, b = c = d = 0, u = 0,
forces 0, except that prescribed forces start at their prescribed value, which is where any
solver projects them).

:func:`trajectory_from_solution` rebuilds q(t), q̇(t), u(t), the end-effector path and the forces
from a solution vector, for the report, without running a solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robobench.errors import BadInput
from robobench.nlp import INF, NLP, ProblemDef
from robobench.problems.collocation import (
    MONOMIAL,
    OCP,
    POLYS,
    Complementarity,
    PathConstraint,
    PointVarBound,
    TerminalConstraint,
    layout_of,
    transcribe,
)
from robobench.problems.registry import ParamSpec, parse_problem_id, register_problem

# ---------------------------------------------------------------------------- constants
#: cart-pole data (Kelly 2017, section 6 and his MATLAB demo)
CARTPOLE = {"m1": 1.0, "m2": 0.3, "l": 0.5, "g": 9.81, "d": 1.0, "u_max": 20.0, "x_max": 2.0}

#: arm cost weights: control effort and posture regularisation (to the robot's q_ref)
K_U = 1e-1
K_Q = 1.0
#: weight of the squared contact forces summed over the points: makes the forces unique away
#: from the prescribed points (they go to zero), small enough not to shape the motion
K_F = 1e-3
#: weight of the lift term -K_LIFT ∫ p_z dt of arm-pick-place
K_LIFT = 1.0

#: arm-reach: target = FK(q_ref + REACH_DELTA) (the same offset for every arm)
REACH_DELTA = np.array([0.6, 0.3, -0.2, 0.3, 0.2, -0.3, 0.0])

#: lwr4 contact geometry: configurations whose end-effector positions define the planes
LWR4_WALL1_Q = np.array([0.0, -0.9, 0.0, 0.9, 0.0, -0.6, 0.0])  # wall 1: x = FK_x
LWR4_WALL2_Q = np.array([0.7, -0.6, 0.0, 1.2, 0.0, -0.9, 0.0])  # wall 2: y = FK_y
LWR4_PICK_Q = np.array([-0.6, -0.8, 0.0, 1.8, 0.0, -0.5, 0.0])  # on the table, t = 0
LWR4_PLACE_Q = np.array([0.6, -0.8, 0.0, 1.8, 0.0, -0.5, 0.0])  # target at T (same height)

POLY_PARAM = ParamSpec(str, "standard", "state parametrisation of the collocation",
                       choices=POLYS)
FRICTION_PARAM = ParamSpec(str, "none", "tangential model: none (mu = 0, sliding free) or "
                           "noslip (f * v_t = 0 in both tangential directions)",
                           choices=("none", "noslip"))


@dataclass(frozen=True)
class Contact:
    """A plane ``n · (p - point) >= 0`` (n: unit normal to the free side) touched by a frame."""

    name: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]

    def tangents(self) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors spanning the plane (for the no-slip rows)."""
        n = np.asarray(self.normal, float)
        a = np.eye(3)[int(np.argmin(np.abs(n)))]
        t1 = np.cross(n, a)
        t1 /= np.linalg.norm(t1)
        return t1, np.cross(n, t1)

    def distance(self, p: Any) -> Any:
        return ca.dot(ca.DM(self.normal), p - ca.DM(self.point))

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "point": list(self.point), "normal": list(self.normal)}


# ---------------------------------------------------------------------------- block, cart-pole
def _sq(u: Any) -> Any:
    return ca.sumsqr(u)


@register_problem("block-1d", "traj", params={
    "N": ParamSpec(int, 10, "collocation intervals", low=1, high=2000),
    "T": ParamSpec(float, 1.0, "horizon (s)", low=1e-3, high=1e3),
    "poly": POLY_PARAM,
}, tags=("same-optimum",))
def block_1d(N: int = 10, T: float = 1.0, poly: str = "standard") -> ProblemDef:
    """Unit mass, min ∫u², x 0 -> 1 rest to rest: J* = 12/T³ exactly for every N."""
    ocp = OCP(nq=1, nu=1, T=T, running_cost=lambda q, v, u, t: _sq(u), q0=[0.0], v0=[0.0],
              qT=[1.0], vT=[0.0], q_names=["x"], u_names=["u"])
    d = transcribe(ocp, N, poly, name="block-1d")
    d.f_best = 12.0 / T**3
    d.info["analytic"] = {"u": "6/T^2 - 12 t/T^3", "J": 12.0 / T**3}
    return d


def cartpole_dynamics(q: Any, v: Any, u: Any) -> Any:
    """Kelly's cart-pole (θ = 0 hanging down): [ẍ, θ̈] as functions of (q, q̇, u)."""
    m1, m2, ell, g = (CARTPOLE[k] for k in ("m1", "m2", "l", "g"))
    s, c = ca.sin(q[1]), ca.cos(q[1])
    ddx = (ell * m2 * s * v[1] ** 2 + u[0] + m2 * g * c * s) / (m1 + m2 * (1 - c**2))
    ddth = -(ell * m2 * c * s * v[1] ** 2 + u[0] * c + (m1 + m2) * g * s) / (
        ell * m1 + ell * m2 * (1 - c**2))
    return ca.vertcat(ddx, ddth)


@register_problem("cartpole-swingup", "traj", params={
    "N": ParamSpec(int, 25, "collocation intervals", low=1, high=2000),
    "T": ParamSpec(float, 2.0, "horizon (s)", low=0.5, high=20.0),
    "poly": POLY_PARAM,
}, tags=("same-optimum",))
def cartpole_swingup(N: int = 25, T: float = 2.0, poly: str = "standard") -> ProblemDef:
    """Kelly's cart-pole swing-up, min ∫u² (J ≈ 58.81 on his branch as N grows)."""
    cp = CARTPOLE
    qT = np.array([cp["d"], np.pi])
    ocp = OCP(nq=2, nu=1, T=T, dynamics=cartpole_dynamics,
              running_cost=lambda q, v, u, t: _sq(u), q0=[0.0, 0.0], v0=[0.0, 0.0], qT=qT,
              vT=[0.0, 0.0], q_lb=[-cp["x_max"], -INF], q_ub=[cp["x_max"], INF],
              u_lb=-cp["u_max"], u_ub=cp["u_max"], q_guess=lambda t: qT * t / T,
              q_names=["x", "theta"], u_names=["force"])
    d = transcribe(ocp, N, poly, name="cartpole-swingup")
    d.info["cartpole"] = dict(cp)
    return d


# ---------------------------------------------------------------------------- arms
def _robot(name: str) -> Any:
    from robobench.problems.robots import load_robot

    return load_robot(name)


def _ee_functions(robot: Any) -> tuple[ca.Function, ca.Function]:
    """(q -> p_ee, (q, q̇) -> ṗ_ee = J(q) q̇) as CasADi Functions, called per point."""
    fk = robot.frame_position(robot.end_effector)
    q = ca.SX.sym("q", robot.nq)
    qd = ca.SX.sym("qd", robot.nq)
    p = fk(q)
    vel = ca.Function(f"{robot.name}_ee_vel", [q, qd], [ca.jtimes(p, q, qd)])
    return fk, vel


def _arm_ocp(robot: Any, T: float, q_start: np.ndarray) -> tuple[OCP, ca.SX]:
    """The kinematic arm OCP shared by all arm problems: rest at q_start, joint limits at the
    grid points, cost K_U ||u||² + K_Q ||q - p||² with p (the posture reference) a parameter."""
    nq = robot.nq
    pref = ca.SX.sym("q_ref", nq)

    def running(q: Any, v: Any, u: Any, t: float) -> Any:
        return K_U * ca.sumsqr(u) + K_Q * ca.sumsqr(q - pref)

    ocp = OCP(nq=nq, nu=nq, T=T, running_cost=running, q0=q_start, v0=np.zeros(nq),
              q_lb=robot.lower, q_ub=robot.upper, state_bounds_at="grid", q_guess=q_start,
              p=pref, p0=np.array(robot.q_ref, float),
              q_names=[f"q{j + 1}" for j in range(nq)], u_names=[f"u{j + 1}" for j in range(nq)])
    return ocp, pref


def _arm_info(d: ProblemDef, robot: Any, contacts: list[Contact], extra: dict[str, Any]
              ) -> ProblemDef:
    d.robot = robot.name
    d.info["robot"] = robot.name
    d.info["ee_frame"] = robot.end_effector
    d.info["contacts"] = [c.as_dict() for c in contacts]
    d.info.update(extra)
    # random starts: joint positions within the limits, other parameters near the guess
    lay = layout_of(d)
    lo = np.where(np.isfinite(d.lbx), d.lbx, d.x0 - 1.0)
    hi = np.where(np.isfinite(d.ubx), d.ubx, d.x0 + 1.0)
    if lay.poly in MONOMIAL:
        a = np.asarray(lay.state_idx)[:, 0, :]
        lo[a] = np.maximum(lo[a], np.broadcast_to(robot.lower, a.shape))
        hi[a] = np.minimum(hi[a], np.broadcast_to(robot.upper, a.shape))
    if "w" in d.var_blocks:  # contact forces: [0, 2 F] (their f >= 0 is added by nlp.py)
        w = d.var_blocks["w"]
        lo[w], hi[w] = 0.0, 2.0 * float(extra.get("force", 1.0))
    fixed = d.lbx == d.ubx
    lo[fixed], hi[fixed] = d.lbx[fixed], d.ubx[fixed]
    d.start_lb, d.start_ub = lo, hi
    return d


ROBOT_PARAM = ParamSpec(str, "lwr4", "7-DoF arm", choices=("lwr4", "panda"))


@register_problem("arm-reach", "traj", params={
    "robot": ROBOT_PARAM,
    "N": ParamSpec(int, 10, "collocation intervals", low=1, high=1000),
    "T": ParamSpec(float, 1.0, "horizon (s)", low=0.1, high=20.0),
    "poly": POLY_PARAM,
}, tags=("trajectory", "same-optimum", "scaling"))
def arm_reach(robot: str = "lwr4", N: int = 10, T: float = 1.0,
              poly: str = "standard") -> ProblemDef:
    """Kinematic arm, rest at q_ref, end effector at FK(q_ref + REACH_DELTA) at T."""
    rob = _robot(robot)
    fk, _ = _ee_functions(rob)
    q_start = np.array(rob.q_ref, float)
    target = np.array(fk(q_start + REACH_DELTA)).reshape(-1)
    ocp, _ = _arm_ocp(rob, T, q_start)
    ocp.terminal_constraints.append(
        TerminalConstraint(lambda q, v: fk(q) - ca.DM(target), 0.0, 0.0, "ee target"))
    d = transcribe(ocp, N, poly, name="arm-reach")
    return _arm_info(d, rob, [], {"target": target.tolist(), "q_start": q_start.tolist()})


def _contact_ocp(rob: Any, T: float, q_start: np.ndarray, contacts: list[Contact],
                 friction: str) -> OCP:
    """Arm OCP plus one normal force per contact at every point: 0 <= f ⟂ d(q) >= 0, the
    squared-force regulariser and, with friction=noslip, f (t_i · J(q) q̇) = 0, i = 1, 2."""
    fk, vel = _ee_functions(rob)
    ocp, _ = _arm_ocp(rob, T, q_start)
    nc = len(contacts)
    ocp.nw = nc  # f >= 0 comes from the pair declaration (nlp.py makes it a bound)
    ocp.w_names = [f"f_{c.name}" for c in contacts]
    for i, c in enumerate(contacts):
        ocp.complementarity.append(Complementarity(
            G=lambda q, v, u, w, t, i=i: w[i],
            H=lambda q, v, u, w, t, c=c: c.distance(fk(q)), name=c.name))
        if friction == "noslip":
            t1, t2 = c.tangents()
            tang = ca.DM(np.vstack([t1, t2]))
            ocp.path_constraints.append(PathConstraint(
                lambda q, v, u, w, t, i=i, tang=tang: w[i] * ca.mtimes(tang, vel(q, v)),
                0.0, 0.0, f"noslip {c.name}"))
    ocp.point_cost = lambda q, v, u, w, t: K_F * ca.sumsqr(w)
    return ocp


def _check_contact_params(problem: str, robot: str, N: int) -> None:
    if robot != "lwr4":
        raise BadInput(f"problem {problem!r}: the contact geometry is defined for the lwr4 "
                       f"only (docs/collocation.md), got robot={robot}")
    if N % 2:
        raise BadInput(f"problem {problem!r}: N must be even so that T/2 is a grid point, "
                       f"got N={N}")


CONTACT_PARAMS = {
    "robot": ParamSpec(str, "lwr4", "arm (the geometry is the lwr4's)", choices=("lwr4",)),
    "N": ParamSpec(int, 10, "collocation intervals (even)", low=2, high=1000),
    "T": ParamSpec(float, 2.0, "horizon (s)", low=0.2, high=20.0),
    "friction": FRICTION_PARAM,
    "force": ParamSpec(float, 10.0, "prescribed normal force (N)", low=1e-3, high=1e3),
    "poly": POLY_PARAM,
}


@register_problem("arm-two-walls", "traj", params=CONTACT_PARAMS,
                  tags=("trajectory", "contact", "scaling"))
def arm_two_walls(robot: str = "lwr4", N: int = 10, T: float = 2.0, friction: str = "none",
                  force: float = 10.0, poly: str = "standard") -> ProblemDef:
    """lwr4 touches wall 1 at T/2 and wall 2 at T with a prescribed force (study's Motion 1)."""
    _check_contact_params("arm-two-walls", robot, N)
    rob = _robot(robot)
    fk, _ = _ee_functions(rob)
    p1 = np.array(fk(LWR4_WALL1_Q)).reshape(-1)
    p2 = np.array(fk(LWR4_WALL2_Q)).reshape(-1)
    walls = [Contact("wall1", (float(p1[0]), 0.0, 0.0), (-1.0, 0.0, 0.0)),
             Contact("wall2", (0.0, float(p2[1]), 0.0), (0.0, -1.0, 0.0))]
    q_start = np.array(rob.q_ref, float)
    ocp = _contact_ocp(rob, T, q_start, walls, friction)
    ocp.w_bounds = [PointVarBound(T / 2, [force, np.nan], [force, np.nan]),
                    PointVarBound(T, [np.nan, force], [np.nan, force])]
    d = transcribe(ocp, N, poly, at_grid=True, name="arm-two-walls")
    return _arm_info(d, rob, walls, {
        "q_start": q_start.tolist(), "force": force, "friction": friction,
        "contact_times": {"wall1": T / 2, "wall2": T}})


@register_problem("arm-pick-place", "traj", params=CONTACT_PARAMS,
                  tags=("trajectory", "contact"))
def arm_pick_place(robot: str = "lwr4", N: int = 10, T: float = 2.0, friction: str = "none",
                   force: float = 10.0, poly: str = "standard") -> ProblemDef:
    """lwr4 on the table at 0 and T (prescribed force), lifts, places (study's Motion 2)."""
    _check_contact_params("arm-pick-place", robot, N)
    rob = _robot(robot)
    fk, _ = _ee_functions(rob)
    pick = np.array(fk(LWR4_PICK_Q)).reshape(-1)
    place = np.array(fk(LWR4_PLACE_Q)).reshape(-1)
    table = Contact("table", (0.0, 0.0, float(pick[2])), (0.0, 0.0, 1.0))
    ocp = _contact_ocp(rob, T, LWR4_PICK_Q.copy(), [table], friction)
    base_cost = ocp.running_cost
    assert base_cost is not None

    def running(q: Any, v: Any, u: Any, t: float) -> Any:
        return base_cost(q, v, u, t) - K_LIFT * fk(q)[2]

    ocp.running_cost = running
    ocp.w_bounds = [PointVarBound(0.0, [force], [force]), PointVarBound(T, [force], [force])]
    ocp.terminal_constraints.append(TerminalConstraint(
        lambda q, v: fk(q)[:2] - ca.DM(place[:2]), 0.0, 0.0, "place xy"))
    d = transcribe(ocp, N, poly, at_grid=True, name="arm-pick-place")
    return _arm_info(d, rob, [table], {
        "q_start": LWR4_PICK_Q.tolist(), "pick": pick.tolist(), "place": place.tolist(),
        "force": force, "friction": friction, "contact_times": {"table": [0.0, T]}})


# ---------------------------------------------------------------------------- plotting data
def _definition(problem: str | ProblemDef | NLP) -> ProblemDef:
    if isinstance(problem, ProblemDef):
        return problem
    if isinstance(problem, NLP):
        return problem.definition
    spec, params, _ = parse_problem_id(problem)
    return spec.builder(**params)


def trajectory_from_solution(problem: str | ProblemDef | NLP, x: Any,
                             samples_per_interval: int = 20) -> dict[str, Any]:
    """numpy arrays for figures, from a stored solution ``x`` (no solver is run).

    Keys: ``t`` (dense times), ``q``, ``qd``, ``qdd``, ``u`` (dense, piecewise constant),
    ``t_points``, ``kind_points``, ``q_points``, ``u_points``, ``w_points`` (point variables),
    and for arms ``ee_pos`` (dense), ``ee_points``, and per contact ``forces[name]`` and
    ``distance[name]`` at the points, plus ``contacts`` (the plane definitions).
    """
    d = _definition(problem)
    lay = layout_of(d)
    x = np.asarray(x, float).reshape(-1)
    if x.size != d.x.numel():
        raise ValueError(f"x has {x.size} entries, the problem has {d.x.numel()}")
    t = np.linspace(0.0, lay.T, lay.N * samples_per_interval + 1)
    q, qd, qdd = lay.state(x, t)
    pts = lay.points(x)
    out: dict[str, Any] = {"t": t, "q": q, "qd": qd, "qdd": qdd, "u": lay.control(x, t),
                           "t_points": pts["t"], "kind_points": pts["kind"],
                           "q_points": pts["q"], "qd_points": pts["qd"], "u_points": pts["u"],
                           "w_points": pts["w"], "q_names": lay.q_names,
                           "w_names": lay.w_names}
    robot_name = d.info.get("robot")
    if robot_name:
        fk = _robot(robot_name).frame_position(d.info["ee_frame"])
        fmap = fk.map(t.size)
        out["ee_pos"] = np.array(fmap(q.T)).T
        out["ee_points"] = np.array(fk.map(pts["t"].size)(pts["q"].T)).T
        out["contacts"] = d.info.get("contacts", [])
        out["forces"], out["distance"] = {}, {}
        for i, c in enumerate(out["contacts"]):
            n, p0 = np.asarray(c["normal"]), np.asarray(c["point"])
            out["forces"][c["name"]] = pts["w"][:, i]
            out["distance"][c["name"]] = (out["ee_points"] - p0) @ n
    return out


__all__ = ["CARTPOLE", "Contact", "K_F", "K_LIFT", "K_Q", "K_U", "arm_pick_place",
           "arm_reach", "arm_two_walls", "block_1d", "cartpole_dynamics", "cartpole_swingup",
           "trajectory_from_solution"]
