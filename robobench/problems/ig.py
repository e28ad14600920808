"""Inverse-geometry problems (the study's problems 3.1 and 3.2).

``arm-ig`` (3.1), a 7-DoF arm (``robot=lwr4|panda``) reaching a point with its tool frame::

    min_q ||q - q_ref||^2   s.t.   p_tool(q) = p*,   lower <= q <= upper

``quadruped-ig`` (3.2), HyQ with a translating base, y = [base x, y, z, 12 joints]::

    min_y ||y - y_ref||^2   s.t.   p_LF(y) = p*               (3)  the left front foot steps
                                   z_RF(y) = z_LH(y) = 0      (2)  two feet stay on the ground
                                   p_RH(y) = p_RH(y_ref)      (3)  the right hind foot stays put
                                   lower <= y <= upper

Targets are reachable by construction, chosen by the integer parameter ``target`` (a seed):

- arm: p* is the tool position of a configuration drawn uniformly in the joint box shrunk by
  :data:`ARM_TARGET_MARGIN` of each joint's range on each side (so a solution exists with no
  joint at a limit);
- quadruped: p* is the LF foot position of y_ref with only the three LF joints moved, by up to
  :data:`LEG_PERTURBATION` rad and within their limits, redrawn until the foot is lifted at least
  5 cm and has moved 5-15 cm (:data:`STEP_RANGE`). That configuration satisfies every other
  constraint exactly (the other feet keep their reference positions), so the problem is feasible
  without any solver at build time.

The cost reference (q_ref, y_ref) is the problem parameter ``p`` (``p0`` = the robot's reference
posture) so that ``NLP.disturb`` moves it; a unit disturbance has size ``disturb_scale`` = the
norm of the box's diagonal ``||upper - lower||`` (for the LWR4 13.9 rad), so ``d`` reads as a
fraction of the configuration space's extent. The default start is the reference posture and
random starts are uniform in the joint (and base) box.

Robot models are imported lazily: listing problems must not load Pinocchio and URDFs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from robobench.nlp import ProblemDef
from robobench.problems.registry import ParamSpec, register_problem

#: fraction of each joint range kept away from the limits when drawing an arm target
ARM_TARGET_MARGIN = 0.05
#: half-width (rad) of the perturbation of the LF joints drawing the quadruped target
LEG_PERTURBATION = 0.6
#: accepted LF foot displacement (m) for the quadruped target
STEP_RANGE = (0.05, 0.15)
#: minimal height (m) of the LF foot target
STEP_MIN_HEIGHT = 0.05
_MAX_DRAWS = 10_000

_TARGET_PARAM = ParamSpec(int, 0, "seed choosing the reachable target", low=0)


def _rng(kind: int, target: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(target), 0x16, kind]))


def _numeric(fun: ca.Function, q: np.ndarray) -> np.ndarray:
    return np.asarray(fun(q), dtype=float).reshape(-1)


@register_problem("arm-ig", "ig", params={
    "robot": ParamSpec(str, "lwr4", "arm model", choices=("lwr4", "panda")),
    "target": _TARGET_PARAM,
}, tags=("posture",))
def arm_ig(robot: str = "lwr4", target: int = 0) -> ProblemDef:
    """Arm inverse geometry: closest posture to q_ref placing the tool at a reachable point."""
    from robobench.problems.robots import load_robot

    r = load_robot(robot)
    kind = ("lwr4", "panda").index(robot)
    rng = _rng(kind, target)
    span = r.upper - r.lower
    lo, hi = r.lower + ARM_TARGET_MARGIN * span, r.upper - ARM_TARGET_MARGIN * span
    q_target = lo + (hi - lo) * rng.random(r.nq)
    tool = r.frame_position(r.end_effector)
    p_star = _numeric(tool, q_target)

    q = ca.SX.sym("q", r.nq)
    q_ref = ca.SX.sym("q_ref", r.nq)
    f = ca.sumsqr(q - q_ref)
    g = tool(q) - ca.DM(p_star)
    lower, upper = np.array(r.lower), np.array(r.upper)
    return ProblemDef(
        name="arm-ig", family="ig", x=q, f=f, g=g, lbg=np.zeros(3), ubg=np.zeros(3),
        lbx=lower, ubx=upper, x0=np.clip(r.q_ref, lower, upper), p=q_ref,
        p0=np.array(r.q_ref), robot=robot, start_lb=lower, start_ub=upper,
        disturb_scale=float(np.linalg.norm(span)),
        var_blocks={"joints": np.arange(r.nq)},
        info={"end_effector": r.end_effector, "target": p_star.tolist(),
              "q_target": q_target.tolist(), "constraints": ["tool x", "tool y", "tool z"]},
    )


@register_problem("quadruped-ig", "ig", params={"target": _TARGET_PARAM},
                  tags=("posture",))
def quadruped_ig(target: int = 0) -> ProblemDef:
    """HyQ inverse geometry: the LF foot steps to a target, RF and LH on the ground, RH fixed."""
    from robobench.problems.robots import load_robot

    r = load_robot("hyq")
    lf, rf, lh, rh = (r.frame_position(f) for f in r.feet)
    y_ref = np.array(r.q_ref)
    p_lf_ref = _numeric(lf, y_ref)
    p_rh_ref = _numeric(rh, y_ref)
    lf_idx = np.array([int(r.model.joints[r.model.getJointId(n)].idx_q)
                       for n in ("lf_haa_joint", "lf_hfe_joint", "lf_kfe_joint")])
    rng = _rng(2, target)
    lo = np.maximum(r.lower[lf_idx], y_ref[lf_idx] - LEG_PERTURBATION)
    hi = np.minimum(r.upper[lf_idx], y_ref[lf_idx] + LEG_PERTURBATION)
    for _ in range(_MAX_DRAWS):
        y_target = y_ref.copy()
        y_target[lf_idx] = lo + (hi - lo) * rng.random(3)
        p_star = _numeric(lf, y_target)
        step = float(np.linalg.norm(p_star - p_lf_ref))
        if p_star[2] >= STEP_MIN_HEIGHT and STEP_RANGE[0] <= step <= STEP_RANGE[1]:
            break
    else:  # pragma: no cover - the acceptance rate is about 10%
        raise RuntimeError(f"quadruped-ig: no target found for seed {target}")

    y = ca.SX.sym("y", r.nq)
    y_ref_sym = ca.SX.sym("y_ref", r.nq)
    f = ca.sumsqr(y - y_ref_sym)
    g = ca.vertcat(lf(y) - ca.DM(p_star), rf(y)[2], lh(y)[2], rh(y) - ca.DM(p_rh_ref))
    lower, upper = np.array(r.lower), np.array(r.upper)
    legs = {}
    for leg in ("lf", "lh", "rf", "rh"):
        legs[f"leg_{leg}"] = np.array([
            int(r.model.joints[r.model.getJointId(f"{leg}_{j}_joint")].idx_q)
            for j in ("haa", "hfe", "kfe")])
    return ProblemDef(
        name="quadruped-ig", family="ig", x=y, f=f, g=g, lbg=np.zeros(8), ubg=np.zeros(8),
        lbx=lower, ubx=upper, x0=np.clip(y_ref, lower, upper), p=y_ref_sym, p0=y_ref,
        robot="hyq", start_lb=lower, start_ub=upper,
        disturb_scale=float(np.linalg.norm(upper - lower)),
        var_blocks={"base": np.arange(3), "joints": np.arange(3, r.nq), **legs},
        info={"feet": list(r.feet), "target_foot": r.feet[0], "target": p_star.tolist(),
              "y_target": y_target.tolist(), "ground_feet": [r.feet[1], r.feet[2]],
              "fixed_foot": r.feet[3], "fixed_position": p_rh_ref.tolist(),
              "constraints": ["lf x", "lf y", "lf z", "rf z", "lh z", "rh x", "rh y", "rh z"]},
    )
