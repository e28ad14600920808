"""HyQ posture with contacts chosen by the solver: ``quadruped-ig-mpcc`` (family ``mpcc``).

The study's quadruped inverse geometry (``quadruped-ig``, ig.py) says which feet stay on the
ground. Here the solver decides: every foot may carry a vertical normal force only while it
touches the ground, a complementarity constraint per foot, and the whole robot must be in static
equilibrium under the forces it chose. Variables (blocks of ``x``, see ``var_blocks``)::

    y  (15)  base translation (3) and the 12 leg joints, HyQ with a translating trunk (robots.py)
    f  (4)   normal force of each foot LF, RF, LH, RH, in units of the robot's weight m g
    h  (4)   height of each foot above the ground, tied to the kinematics by h_i = z_i(y)

Problem (plain variant, ``support=0, noslip=0``; n = 23, 10 equality rows, 4 pairs)::

    min  ||y - y_ref||^2 + K_FORCE ||f||^2
    s.t. p_LF(y) = p*                                   (3)  foot 0 reaches a point above ground
         h_i = z_i(y)                                   (4)
         sum_i f_i = 1                                  (1)  vertical force balance, f in m g
         sum_i f_i (p_i(y) - c(y))_x,y = 0              (2)  moments about the centre of mass c
         0 <= f_i ⟂ h_i >= 0                        (4 pairs)  force only where in contact
         lower <= y <= upper

The moment rows are the x and y components of sum_i (p_i - c) x (f_i e_z) (the z component
vanishes for vertical forces), divided by m g: with sum f = 1 they say that the horizontal
projection of the centre of mass is the force-weighted mean of the loaded feet, i.e. lies in
their convex hull. c(y) is ``Robot.com()`` (Pinocchio's inertias, symbolic). Since p* is at
least LIFT_RANGE[0] above the ground, h_LF > 0 forces f_LF = 0; the solver chooses which of the
other feet carry the weight. At the reference posture the centre of mass lies on the LF side of
the RF-LH diagonal. The best posture found (IPOPT, any start) stands on that diagonal, RF and LH
loaded, LF and RH in the air (contact mode ``GHHG``): a two-foot support, the CoM exactly on the
segment. Keeping RH on the ground with zero force (``GHHB``, a biactive pair) is a worse local
solution that product-eq transcriptions tend to stop at. The ``support=3`` variant excludes both.

Why the height variables h: a height used in two pairs (``support=3``) would, as an expression,
be transcribed into two identical rows z_i(y) >= 0 (dependent active constraints); as a variable
it is one bound. The four contact pairs are always the first four, f_i ⟂ h_i between plain
variables, and :func:`~robobench.problems.mpcc.contact_mode` labels the feet by its first four
characters ('G': foot in the air carrying nothing, 'H': on the ground, 'B': on the ground
carrying nothing, '-': complementarity violated).

Force weight: K_FORCE = 1e-2 per (m g)^2, i.e. 1e-2 / (86.8 kg * 9.81 m/s^2)^2 = 1.4e-8 per N^2.
Forces are in body weights so that they are O(1) like the posture variables; the force term
(about 3e-3 for three loaded feet) only picks the least-norm force distribution when more feet
than needed are loaded (the equilibrium has a null space) and keeps the Hessian regular, without
competing with the posture cost (about 0.1). A weight of 1e-4 per N^2 would make it about 20
and turn the problem into a force-distribution problem.

Variant ``support=3`` (three feet needed, CoM margin; n = 39, 22 equality rows, 8 pairs). The
equilibrium must also hold, with the same contacts, for the centre of mass displaced by
SUPPORT_MARGIN = delta = 0.05 m in each of the four directions +-x, +-y: virtual force sets fv_k
(4 x 4 more variables, fv >= 0), each with sum_i fv_k,i = 1 and
sum_i fv_k,i (p_i - c - delta d_k)_x,y = 0, and per foot the pair
0 <= sum_k fv_k,i ⟂ h_i >= 0 (no virtual force where the foot is in the air). A force set exists
for a CoM position exactly when that position lies in the convex hull of the feet on the ground,
so the variant requires the diamond {c +- delta e_x, c +- delta e_y} inside the support polygon:
the moment is balanced about both axes with a margin delta. Two feet span a segment, which
contains no diamond, so every two-foot support (the diagonal one in particular) is infeasible;
the triangle RF-LH-RH (inradius about 0.2 m) has room for the diamond, so three-foot supports
remain feasible. The virtual forces are a certificate, not physical forces; they cost
K_FORCE ||fv_k||^2 each for the same regularity reason as f. One pair per foot (not one per
virtual force) keeps product-eq transcriptions square enough for IPOPT: 16 virtual pairs would
give 42 equality rows for 39 variables, which IPOPT refuses ("not enough degrees of freedom").
The price: the transcription adds the row sum_k fv_k,i >= 0, implied by the bounds fv >= 0, so
at a lifted foot those active constraints are dependent (MFCQ holds, LICQ does not).

Variant ``noslip=1`` (loaded feet stay at their stance points; 4 more variables, 16 inequality
rows, 4 pairs). The stance points s_i are the reference footholds (feet of y_ref). Exactly
f_i * max(|dx_i|, |dy_i|) = 0, d = p_i,xy(y) - s_i, written smoothly with a variable sigma_i >= 0
bounding the displacement in the max-norm, sigma_i -+ dx_i >= 0, sigma_i -+ dy_i >= 0, and the
pair 0 <= f_i ⟂ sigma_i >= 0: a loaded foot has sigma_i = 0, hence no horizontal displacement; a
foot carrying nothing may move. A cost K_SLACK sigma_i^2 (1e-3 per m^2, about 1e-5 for the
lifted LF foot) makes sigma_i = max(|dx_i|, |dy_i|) unique. Unlike f_i (dx^2 + dy^2) = 0, whose
gradient vanishes exactly where it binds, every row here has a nonzero gradient (at a loaded
foot the four rows and sigma's bound are dependent but satisfy MFCQ).

Target ``target`` (seed): a feasible posture is constructed without any solver: the base is
shifted so that the centre of mass lies inside the RF-LH-RH triangle, 7-10 cm from the RF-LH
diagonal (farther than the margin diamond needs), the RF, LH and RH legs are solved (Newton, 3
joints each) to keep their reference footholds, and the LF leg to a point 6-12 cm above the
ground near its foothold; p* is the LF foot of that posture. With forces from the 3x3 balance
equations it satisfies every variant's constraints; it is ``info["feasible_point"]``.

The cost reference y_ref = q_ref (feet on the ground) is the parameter ``p`` so that
``NLP.disturb`` moves it (unit disturbance: ||upper - lower||, as quadruped-ig). Default start:
y_ref with a quarter of the weight on each foot (and each virtual set), heights 0; random starts
uniform in the joint and base box, forces in [0, 1], heights in [0, 0.2] m, sigma in [0, 0.1] m.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef
from robobench.problems.mpcc import contact_mode
from robobench.problems.registry import ParamSpec, register_problem

#: weight of the squared forces, per (m g)^2 (see the module docstring)
K_FORCE = 1e-2
#: weight of the squared no-slip slacks, per m^2
K_SLACK = 1e-3
#: centre-of-mass margin (m) of the support=3 variant
SUPPORT_MARGIN = 0.05
#: directions of the margin displacements
MARGIN_DIRECTIONS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
#: height range (m) of the LF target above the ground
LIFT_RANGE = (0.06, 0.12)
#: distance (m) of the constructed posture's CoM from the RF-LH diagonal
COM_DISTANCE_RANGE = (0.07, 0.10)
_LEGS = ("lf", "rf", "lh", "rh")  # the order of Robot.feet
_MAX_DRAWS = 200

__all__ = ["K_FORCE", "K_SLACK", "SUPPORT_MARGIN", "contact_mode", "quadruped_ig_mpcc"]


def _leg_q_index(model: Any, leg: str) -> np.ndarray:
    return np.array([int(model.joints[model.getJointId(f"{leg}_{j}_joint")].idx_q)
                     for j in ("haa", "hfe", "kfe")])


def _leg_ik(model: Any, data: Any, q: np.ndarray, frame: int, idx: np.ndarray,
            goal: np.ndarray) -> bool:
    """Newton on the 3 joints ``idx`` placing ``frame`` at ``goal`` (q updated in place).
    True when converged to 1e-13 m within the joint limits."""
    import pinocchio as pin

    for _ in range(50):
        pin.framesForwardKinematics(model, data, q)
        err = goal - data.oMf[frame].translation
        if np.linalg.norm(err) < 1e-13:
            break
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:3, idx]
        q[idx] += np.linalg.lstsq(J, err, rcond=None)[0]
    else:
        return False
    return bool(np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit))


def _support_forces(P: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Forces (sum 1) of three feet at P (3 x 2, horizontal) balancing a CoM at c."""
    A = np.vstack([np.ones(3), P[:, 0], P[:, 1]])
    return np.linalg.solve(A, np.array([1.0, c[0], c[1]]))


def construct_feasible_posture(target: int) -> dict[str, np.ndarray]:
    """A posture with LF lifted and RF, LH, RH at their reference footholds, its CoM inside the
    RF-LH-RH triangle with more than the support=3 margin, and the forces balancing it.

    Deterministic in ``target``. Keys: ``y``, ``p_star`` (LF foot), ``f`` (4, LF = 0), ``fv``
    (4 x 4 virtual forces of the margin directions), ``stance`` (4 x 3 reference footholds),
    ``feet`` (4 x 3 feet of ``y``) and ``heights`` (their z).
    """
    import pinocchio as pin

    from robobench.problems.robots import load_robot

    r = load_robot("hyq")
    model = r.model
    data = model.createData()
    fids = [model.getFrameId(f) for f in r.feet]
    legs = [_leg_q_index(model, leg) for leg in _LEGS]
    q_ref = np.array(r.q_ref)
    pin.framesForwardKinematics(model, data, q_ref)
    stance = np.array([data.oMf[i].translation.copy() for i in fids])
    stance[:, 2] = 0.0
    # the RF-LH diagonal: midpoint, unit direction, unit normal pointing away from LF
    mid = 0.5 * (stance[1, :2] + stance[2, :2])
    u = stance[2, :2] - stance[1, :2]
    u /= np.linalg.norm(u)
    n = np.array([u[1], -u[0]])
    if n @ (stance[3, :2] - mid) < 0:
        n = -n
    rng = np.random.default_rng(np.random.SeedSequence([int(target), 0xC047]))
    for _ in range(_MAX_DRAWS):
        c_goal = mid + rng.uniform(-0.05, 0.05) * u + rng.uniform(*COM_DISTANCE_RANGE) * n
        lf_goal = stance[0] + np.array([rng.uniform(-0.04, 0.08), rng.uniform(-0.04, 0.04),
                                        rng.uniform(*LIFT_RANGE)])
        q = q_ref.copy()
        shift = np.array([0.0, 0.0, rng.uniform(-0.03, 0.0)])
        ok = False
        for _ in range(40):
            q[:3] = q_ref[:3] + shift
            ok = all(_leg_ik(model, data, q, fids[i], legs[i], stance[i]) for i in (1, 2, 3))
            ok = ok and _leg_ik(model, data, q, fids[0], legs[0], lf_goal)
            if not ok:
                break
            err = c_goal - pin.centerOfMass(model, data, q)[:2]
            if np.linalg.norm(err) < 1e-12:
                break
            shift[:2] += err
        if not ok or not np.all((q >= r.lower) & (q <= r.upper)):
            continue
        pin.framesForwardKinematics(model, data, q)
        P = np.array([data.oMf[i].translation.copy() for i in fids])
        c = pin.centerOfMass(model, data, q)[:2]
        f = np.concatenate([[0.0], _support_forces(P[1:, :2], c)])
        fv = np.array([np.concatenate([[0.0], _support_forces(
            P[1:, :2], c + SUPPORT_MARGIN * np.asarray(d))]) for d in MARGIN_DIRECTIONS])
        if P[0, 2] >= LIFT_RANGE[0] - 1e-9 and f[1:].min() > 0 and fv[:, 1:].min() > 0:
            return {"y": q, "p_star": P[0].copy(), "f": f, "fv": fv, "stance": stance,
                    "feet": P, "heights": P[:, 2].copy()}
    raise RuntimeError(f"quadruped-ig-mpcc: no feasible posture found for target={target}")


@register_problem("quadruped-ig-mpcc", "mpcc", params={
    "support": ParamSpec(int, 0, "0: any support; 3: CoM margin, at least three feet needed",
                         choices=(0, 3)),
    "noslip": ParamSpec(int, 0, "1: loaded feet keep their reference footholds", choices=(0, 1)),
    "target": ParamSpec(int, 0, "seed choosing the reachable LF target", low=0),
}, tags=("posture", "contact"))
def quadruped_ig_mpcc(support: int = 0, noslip: int = 0, target: int = 0) -> ProblemDef:
    """HyQ posture with the LF foot at a target and contacts chosen by the solver (MPCC)."""
    from robobench.problems.robots import load_robot

    r = load_robot("hyq")
    built = construct_feasible_posture(target)
    p_star, stance = built["p_star"], built["stance"]
    y = ca.SX.sym("y", r.nq)
    fz = ca.SX.sym("f", 4)
    h = ca.SX.sym("h", 4)
    y_ref = ca.SX.sym("y_ref", r.nq)
    P = [r.frame_position(foot)(y) for foot in r.feet]
    c = r.com()(y)
    blocks = _Blocks()
    blocks.add("y", y, x0=r.q_ref, lbx=r.lower, ubx=r.upper, lo=r.lower, hi=r.upper,
               feasible=built["y"])
    blocks.add("f", fz, x0=0.25, lbx=0.0, ubx=INF, lo=0.0, hi=1.0, feasible=built["f"])
    blocks.add("h", h, x0=0.0, lbx=0.0, ubx=INF, lo=0.0, hi=0.2, feasible=built["heights"])

    def balance(forces: ca.SX, offset: tuple[float, float]) -> list[ca.SX]:
        return [ca.sum1(forces) - 1,
                sum(forces[i] * (P[i][0] - c[0] - offset[0]) for i in range(4)),
                sum(forces[i] * (P[i][1] - c[1] - offset[1]) for i in range(4))]

    rows = _Rows()
    rows.eq(["lf x", "lf y", "lf z"], [P[0][j] - p_star[j] for j in range(3)])
    rows.eq([f"h {leg}" for leg in _LEGS], [h[i] - P[i][2] for i in range(4)])
    rows.eq(["force sum", "moment y", "moment x"], balance(fz, (0.0, 0.0)))
    G: list[ca.SX] = [fz[i] for i in range(4)]
    H: list[ca.SX] = [h[i] for i in range(4)]
    pair_names = [f"f_{leg} ⟂ h_{leg}" for leg in _LEGS]
    cost = ca.sumsqr(y - y_ref) + K_FORCE * ca.sumsqr(fz)

    if support == 3:
        nd = len(MARGIN_DIRECTIONS)
        fv = ca.SX.sym("fv", 4 * nd)  # direction-major: fv[4k + i] = set k, foot i
        blocks.add("fv", fv, x0=0.25, lbx=0.0, ubx=INF, lo=0.0, hi=1.0,
                   feasible=built["fv"].reshape(-1))
        for k, d in enumerate(MARGIN_DIRECTIONS):
            fk = fv[4 * k:4 * k + 4]
            rows.eq([f"margin {k} force sum", f"margin {k} moment y", f"margin {k} moment x"],
                    balance(fk, (SUPPORT_MARGIN * d[0], SUPPORT_MARGIN * d[1])))
            cost = cost + K_FORCE * ca.sumsqr(fk)
        G += [sum(fv[4 * k + i] for k in range(nd)) for i in range(4)]
        H += [h[i] for i in range(4)]
        pair_names += [f"sum_k fv_k,{leg} ⟂ h_{leg}" for leg in _LEGS]
    if noslip == 1:
        sig = ca.SX.sym("sigma", 4)
        dxy = built["feet"][:, :2] - stance[:, :2]
        blocks.add("sigma", sig, x0=0.0, lbx=0.0, ubx=INF, lo=0.0, hi=0.1,
                   feasible=np.max(np.abs(dxy), axis=1))
        for i, leg in enumerate(_LEGS):
            dx, dy = P[i][0] - stance[i, 0], P[i][1] - stance[i, 1]
            rows.ge([f"noslip {leg} {side}" for side in ("+x", "-x", "+y", "-y")],
                    [sig[i] - dx, sig[i] + dx, sig[i] - dy, sig[i] + dy])
        cost = cost + K_SLACK * ca.sumsqr(sig)
        G += [fz[i] for i in range(4)]
        H += [sig[i] for i in range(4)]
        pair_names += [f"f_{leg} ⟂ sigma_{leg}" for leg in _LEGS]

    x = ca.vertcat(*blocks.syms)
    var_blocks = dict(blocks.index)
    var_blocks["base"] = np.arange(3)
    var_blocks["joints"] = np.arange(3, r.nq)
    span = np.array(r.upper) - np.array(r.lower)
    return ProblemDef(
        name="quadruped-ig-mpcc", family="mpcc", x=x, f=cost, g=ca.vertcat(*rows.exprs),
        lbg=np.array(rows.lb), ubg=np.array(rows.ub), lbx=blocks.cat("lbx"),
        ubx=blocks.cat("ubx"), x0=blocks.cat("x0"), p=y_ref, p0=np.array(r.q_ref),
        comp_G=ca.vertcat(*G), comp_H=ca.vertcat(*H), robot="hyq",
        start_lb=blocks.cat("lo"), start_ub=blocks.cat("hi"),
        disturb_scale=float(np.linalg.norm(span)), var_blocks=var_blocks,
        info={"feet": list(r.feet), "target_foot": r.feet[0], "target": p_star.tolist(),
              "stance": stance.tolist(), "feasible_point": blocks.cat("feasible"),
              "contact_pairs": [0, 1, 2, 3], "pair_names": pair_names,
              "constraints": rows.labels,
              "support_margin": SUPPORT_MARGIN if support == 3 else 0.0,
              "k_force": K_FORCE, "k_slack": K_SLACK if noslip else 0.0},
    )


class _Blocks:
    """Variable blocks with their numeric companions (start, bounds, start box, feasible point)."""

    def __init__(self) -> None:
        self.syms: list[ca.SX] = []
        self.index: dict[str, np.ndarray] = {}
        self._vals: dict[str, list[np.ndarray]] = {}
        self._n = 0

    def add(self, name: str, sym: ca.SX, **values: Any) -> None:
        k = sym.numel()
        self.syms.append(sym)
        self.index[name] = np.arange(self._n, self._n + k)
        self._n += k
        for key, v in values.items():
            arr = np.broadcast_to(np.asarray(v, float), (k,)).copy()
            self._vals.setdefault(key, []).append(arr)

    def cat(self, key: str) -> np.ndarray:
        return np.concatenate(self._vals[key])


class _Rows:
    """Constraint rows with bounds and labels."""

    def __init__(self) -> None:
        self.exprs: list[ca.SX] = []
        self.lb: list[float] = []
        self.ub: list[float] = []
        self.labels: list[str] = []

    def eq(self, labels: list[str], exprs: list[ca.SX]) -> None:
        self._add(labels, exprs, 0.0, 0.0)

    def ge(self, labels: list[str], exprs: list[ca.SX]) -> None:
        self._add(labels, exprs, 0.0, INF)

    def _add(self, labels: list[str], exprs: list[ca.SX], lo: float, hi: float) -> None:
        self.exprs += exprs
        self.labels += labels
        self.lb += [lo] * len(exprs)
        self.ub += [hi] * len(exprs)
