"""HyQ finds its own gait: ``quadruped-walk`` (family ``traj``, tags locomotion + contact).

Contact-implicit locomotion: no contact schedule, no foot reference. The floating-base HyQ
(``hyq-float``) with the centroidal dynamics of :mod:`robobench.problems.centroidal` (state
z = [q, c, k], forces in body weights m g) in the study's collocation scheme (collocation.py),
N intervals on [0, T], everything imposed at the 2 N collocation points.

Variables per collocation point, besides the state polynomials: the control u = [q'' (18),
f (12), tau (3)] (piecewise constant, one value per point) and the point variables
w = [q_p (18), v_p (18), h (4)]. Equality rows tie them to the model: q_p = q, v_p = q' (the
state lifted to the point, so that the kinematics' second derivatives stay in one point's
variables: a third of the Hessian), h_i = foot height, the centroidal momentum rows, and
tau = sum_i (r_i(q_p) - c) x f_i, so that the dynamics are linear: q'' = a,
c'' = g (sum f - e_z), k'' = g tau. Per foot i (LF, RF, LH, RH) and collocation point, with
h_i the height of the foot above the ground z = 0 and v_i its velocity:

    0 <= f_n,i  ⟂  h_i >= 0                                 (the contact, one pair)
    -K_CLEAR h_i <= v_x,i, v_y,i <= K_CLEAR h_i             (clearance law, 4 rows)
    friction=noslip:  f_n,i v_x,i = f_n,i v_y,i = 0 (2 rows; noslip_rows=0: left out, as the
                      clearance law and the pair imply them), |f_x|, |f_y| <= f_n (4 rows)
    friction=cone:    |f_x,i|, |f_y,i| <= mu f_n,i          (linearised Coulomb pyramid, 4 rows)

The clearance law lets a foot move sideways only as fast as K_CLEAR = 25 /s times its height
(1 m/s at 4 cm): a foot on the ground has v_t = 0, and a foot that travels must lift. Without
it a foot carrying nothing may skate along the ground at h = 0 (the pair holds), which is the
first "gait" every solver found. The tangential bound on the force makes a lifted foot carry no
tangential force either (|f_t| <= f_n); mu = 1 under noslip is wide enough never to bind a walk.

Task: the base travels d along x in T seconds.
- ``periodic=0``: start standing still at the reference posture (q_ref, CoM above the feet),
  end standing still at the same posture shifted by d (every foot must step: HyQ's legs could
  otherwise reach d = 0.3 m without stepping); all feet on the ground at the first and last
  collocation points too (:func:`_stand_at_the_ends`).
- ``periodic=1``: one gait cycle, z(T) = z(0) + d e_x in q and c, z'(T) = z'(0); the start is
  free but for the gauge base x(0) = x_ref, k(0) = 0.

Cost (integrated by the scheme's quadrature)::

    ∫ K_F ||f||^2 + K_V ||q'_joints||^2 + K_A ||q''||^2 + K_Q ||q_joints - q_ref||^2 dt
      + h_grid K_TD sum_points sum_i v_z,i^2 / (1 + h_i / H_TD)

effort (forces, joint velocities) plus a small regularisation (accelerations, posture) and a
touchdown penalty: vertical foot speed near the ground costs, so feet land softly rather than
hitting the ground at the last collocation point before contact.

Start (the study's): standing still at the start pose, the weight shared by the least-norm
static forces (:func:`static_forces`), zero acceleration. Random starts: that start plus a
seeded uniform perturbation of +-START_RADIUS on every free variable (clipped to the bounds).

Joint and orientation limits: the model's (URDF joints, HYQ_FLOAT_ANGLES), at the grid points;
base x within [x_ref - 0.2, x_ref + d + 0.2], y within +-0.2 m.

State basis: ``poly=standard`` (a, b, c, d) by default; ``poly=scaled`` (a, b, c h, d h^2,
collocation_layout.basis_matrix) makes every coefficient move q' by O(1), where the standard
joint coefficients d have curvature 1e-7, below the inertia corrections of Newton solvers. It
helps Ipopt and al on the prescribed schedule but not al on the free problem (one run each,
docs/locomotion.md, "Fourth session"), so the default is unchanged.

Size at the defaults (N = 20): n = 4 840 variables (N (4 * 24 + 2 * (33 + 40))), 160 pairs,
both sides plain variables (bounds).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robobench.errors import BadInput
from robobench.nlp import INF, ProblemDef
from robobench.problems import centroidal as cen
from robobench.problems.collocation import (
    OCP,
    BoundaryConstraint,
    Complementarity,
    PathConstraint,
    TerminalConstraint,
    transcribe,
)
from robobench.problems.registry import ParamSpec, register_problem
from robobench.problems.trajectory import POLY_PARAM

#: clearance law: |v_t| <= K_CLEAR h (1/s)
K_CLEAR = 25.0
#: cost weights (forces in body weights, velocities in rad/s or m/s)
K_F = 1.0
K_V = 1e-2
K_A = 1e-5
K_Q = 1e-2
K_TD = 1e-1
#: height scale of the touchdown penalty (m)
H_TD = 0.02
#: tangential force bound under friction=noslip, in units of the normal force
MU_NOSLIP = 1.0
#: largest normal force per foot (body weights)
F_MAX = 3.0
#: half-width of the random-start perturbation
START_RADIUS = 0.05
#: base x margin beyond [x_ref, x_ref + d] and y half-width (m)
BASE_MARGIN = 0.2
LEGS = ("LF", "RF", "LH", "RH")

PARAMS = {
    "d": ParamSpec(float, 0.3, "distance the base travels along x (m)", low=0.0, high=1.0),
    "T": ParamSpec(float, 1.0, "horizon (s)", low=0.2, high=5.0),
    "N": ParamSpec(int, 20, "collocation intervals", low=2, high=200),
    "periodic": ParamSpec(int, 0, "1: one gait cycle (final state = initial, base shifted by d)",
                          choices=(0, 1)),
    "friction": ParamSpec(str, "noslip", "tangential contact: noslip (f_n v_t = 0) or cone "
                          "(linearised Coulomb pyramid)", choices=("noslip", "cone")),
    "mu": ParamSpec(float, 0.7, "friction coefficient of friction=cone", low=0.05, high=2.0),
    "ratios": ParamSpec(int, 0, "1: the two-sided laws |v_t| <= K h (clearance, at the points "
                        "and the grid points) and |f_t| <= mu f_n (friction) as v_t = K h s, "
                        "f_t = mu f_n r with s, r in [-1, 1] (equalities, more variables: "
                        "_foot_rows); 0: as inequalities", choices=(0, 1)),
    "noslip_rows": ParamSpec(int, 1, "friction=noslip: 1 imposes f_n v_t = 0 (2 rows per foot "
                             "and point); 0 leaves them out (implied by the clearance law and "
                             "the pair: _foot_rows); never imposed with contacts=",
                             choices=(0, 1)),
    "coupling": ParamSpec(str, "momentum", "CoM rows at the collocation points: momentum "
                          "(h_lin / m = c', h_ang / m = k'; com(q) = c once, at t = 0) or full "
                          "(com(q) = c too: nearly dependent rows, _model_rows)",
                          choices=("momentum", "full")),
    "poly": POLY_PARAM,
    "contacts": ParamSpec(str, "", "prescribed schedule (reference rows): per foot LF.RF.LH.RH "
                          "a string of 1 (stance) / 0 (swing), one per collocation point; "
                          "empty: the solver chooses"),
}


def _schedule(contacts: str, n_points: int) -> np.ndarray | None:
    """The prescribed stance mask (4 x n_points) or None; BadInput on a malformed one."""
    if not contacts:
        return None
    parts = contacts.split(".")
    if len(parts) != 4 or any(len(p) != n_points or set(p) - {"0", "1"} for p in parts):
        raise BadInput(f"problem 'quadruped-walk': contacts must be 4 strings of 0/1 of length "
                       f"{n_points} (2 N) joined by '.', got {contacts!r}")
    return np.array([[c == "1" for c in p] for p in parts])


def static_forces(m: cen.CentroidalModel, q: np.ndarray) -> np.ndarray:
    """Vertical foot forces (body weights, 12 entries) holding the robot still at q: the
    least-norm solution of sum f = 1, sum (r_k - c) x f_k e_z = 0 (HyQ's CoM is not centred
    between its feet, so a quarter of the weight on each foot would tip it)."""
    r = np.asarray(m.feet(q))
    c = np.asarray(m.com(q)).ravel()
    A = np.vstack([np.ones(4), r[1] - c[1], r[0] - c[0]])
    fz = np.linalg.lstsq(A, np.array([1.0, 0.0, 0.0]), rcond=None)[0]
    if fz.min() <= 0:
        raise ValueError(f"the standing posture cannot be held with pushing forces: {fz}")
    return np.column_stack([np.zeros(4), np.zeros(4), fz]).reshape(-1)


#: layout of the point variables w: the point's configuration q_p (18) and velocity v_p (18),
#: copies of the state's (linear rows), the foot heights h (4) and, with ratios=1, the
#: speed ratios s (8: s_x, s_y per foot, from _S); of the controls: q'' (18),
#: forces f_i = u[18+3i:21+3i], the moment tau (3) of the forces about the CoM and, with
#: ratios=1, the grid points' speed ratios (8, from NU) and the force ratios r (8, from _R)
NW = 2 * cen.NQ + 4
NW_RATIO = NW + 8
NU = cen.NU + 3
TAU = cen.NU
_H = 2 * cen.NQ
_S = _H + 4
_R = NU + 8
#: weight of the ratios' regularisation (ratios=1): s is free at a foot on the ground (v_t = 0
#: whatever s), r at a foot in the air (f_t = 0 whatever r), and a small cost keeps the reduced
#: Hessian regular there
K_S = 1e-4


def _f(u: Any, i: int) -> Any:
    return u[cen.NQ + 3 * i:cen.NQ + 3 * i + 3]


class _Feet:
    """Feet positions and velocities of a point, from its lifted (q_p, v_p), built once per
    point: every callable of a point receives the same w object, and each call of a CasADi
    Function on it would inline a fresh copy of the kinematics."""

    def __init__(self, m: cen.CentroidalModel):
        self.m = m
        self._memo: dict[int, tuple[Any, Any, Any]] = {}

    def __call__(self, w: Any) -> tuple[Any, Any]:
        hit = self._memo.get(id(w))
        if hit is None or hit[0] is not w:
            q, v = w[:cen.NQ], w[cen.NQ:2 * cen.NQ]
            hit = (w, self.m.feet(q), self.m.feet_vel(q, v))
            self._memo[id(w)] = hit
        return hit[1], hit[2]


def _model_rows(m: cen.CentroidalModel, feet: _Feet, coupling: str = "momentum"
                ) -> list[PathConstraint]:
    """The rows tying the point variables to the model (equalities, collocation points): the
    lifted state, the foot heights, the centroidal coupling and the moment of the forces.

    Lifting q and q' to point variables keeps the kinematics' second derivatives within one
    point's 40 variables: written on the state polynomials, every kinematic row would depend on
    the interval's 4 x 18 coefficients, and the Lagrangian Hessian would have 16 times the
    entries (2.2 M instructions at N = 4 instead of a few hundred thousand).

    The coupling rows are the momentum's, h_lin / m = c' and h_ang / m = k', and, with
    ``coupling="full"``, com(q) = c as well. That fixes c twice: c is a cubic per interval
    (C^1, c'' from the forces), so value and slope rows at both points make it the Hermite
    interpolant of com(q(t)), and its continuity then asks the kinematics for conditions of
    sensitivity O(h^4); on the first interval (fixed start at rest) the rows nearly cancel.
    Measured (docs/locomotion.md): 17 exactly dependent equalities of 706 on a prescribed
    N = 3 walk, singular values 1e-9 (of 20) at the first point at N = 10, and Ipopt's
    restoration stalled on com_z - c_z of the end intervals. The default ``"momentum"`` keeps
    one position row, at t = 0 (the fixed start, or the cycle's row: :func:`_ends`): c is
    the integral of its momentum rows, like k."""

    def lift(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        return ca.vertcat(w[:cen.NQ] - z[:cen.NQ], w[cen.NQ:_H] - zd[:cen.NQ])

    def height(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        return w[_H:_S] - feet(w)[0][2, :].T

    first = 0 if coupling == "full" else 3

    def couple(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        zz = ca.vertcat(w[:cen.NQ], z[cen.NQ:])
        zzd = ca.vertcat(w[cen.NQ:_H], zd[cen.NQ:])
        return m.coupling(zz, zzd)[first:]

    def moment(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        c, r = z[cen.NQ:cen.NQ + 3], feet(w)[0]
        tau = sum((ca.cross(r[:, i] - c, _f(u, i)) for i in range(4)), ca.SX.zeros(3, 1))
        return u[TAU:TAU + 3] - tau

    return [PathConstraint(fn, 0.0, 0.0, name, where="collocation") for fn, name in (
        (lift, "lifted state"), (height, "foot heights"), (couple, "centroidal coupling"),
        (moment, "moment of the forces"))]


def _foot_rows(feet: _Feet, friction: str, mu: float, noslip_rows: int = 1,
               ratios: bool = False, prescribed: bool = False) -> list[PathConstraint]:
    """Clearance law and friction rows per foot (module docstring), at the collocation points.

    The no-slip products f_n v_t = 0 (``noslip_rows=1``) add nothing to the feasible set: a
    foot with f_n > 0 has h = 0 (the pair), and then the clearance law gives |v_t| <= 0. At a
    stance foot they are two more active rows in the span of (dh, dv_x, dv_y), beside the h
    bound, the pair's row and the four clearance rows, and their multipliers carry the
    indefinite curvature lam (df_n dv_t) into the Lagrangian; ``noslip_rows=0`` leaves them
    out (the friction bound |f_t| <= f_n stays).

    ``ratios=1`` writes the clearance law as v_t = K_CLEAR h s_t with s_t in [-1, 1]
    (point variables): the same set, but a foot on the ground (h = 0, prescribed or chosen)
    gets v_t = 0 as two equalities with independent gradients (dv_t - K s_t dh), where the
    four inequalities K h -+ v_t >= 0 pinch v_t to 0 with no interior (an interior-point
    method's worst case) and are, with the h bound, five active rows in a 3-dimensional
    span. Likewise the friction pyramid as f_t = bound f_n r_t, r_t in [-1, 1] (controls):
    at a foot in the air (f_n = 0) |f_t| <= bound f_n pinches f_t to 0 the same way.

    With a ``prescribed`` schedule the products are never imposed: at a swing point f_n is
    fixed at 0 and the row is 0 = 0 (a zero row of the Jacobian on the free variables: 14
    of the 14 dependent rows of a prescribed N = 3 walk), at a stance point h is fixed at 0
    and the clearance law already gives v_t = 0."""
    rows: list[PathConstraint] = []
    bound = MU_NOSLIP if friction == "noslip" else mu
    for i, leg in enumerate(LEGS):
        def clear(z: Any, zd: Any, u: Any, w: Any, t: float, i: int = i) -> Any:
            hk, v = K_CLEAR * w[_H + i], feet(w)[1][:, i]
            return ca.vertcat(hk - v[0], hk + v[0], hk - v[1], hk + v[1])

        def ratio(z: Any, zd: Any, u: Any, w: Any, t: float, i: int = i) -> Any:
            hk, v = K_CLEAR * w[_H + i], feet(w)[1][:, i]
            return ca.vertcat(v[0] - hk * w[_S + 2 * i], v[1] - hk * w[_S + 2 * i + 1])

        def cone(z: Any, zd: Any, u: Any, w: Any, t: float, i: int = i) -> Any:
            f = _f(u, i)
            return ca.vertcat(bound * f[2] - f[0], bound * f[2] + f[0], bound * f[2] - f[1],
                              bound * f[2] + f[1])

        def cone_ratio(z: Any, zd: Any, u: Any, w: Any, t: float, i: int = i) -> Any:
            f, r = _f(u, i), u[_R + 2 * i:_R + 2 * i + 2]
            return ca.vertcat(f[0] - bound * f[2] * r[0], f[1] - bound * f[2] * r[1])

        if ratios:
            rows.append(PathConstraint(ratio, 0.0, 0.0, f"clearance {leg}",
                                       where="collocation"))
            rows.append(PathConstraint(cone_ratio, 0.0, 0.0, f"friction {leg}",
                                       where="collocation"))
        else:
            rows.append(PathConstraint(clear, 0.0, INF, f"clearance {leg}",
                                       where="collocation"))
            rows.append(PathConstraint(cone, 0.0, INF, f"friction {leg}", where="collocation"))
        if friction == "noslip" and noslip_rows and not prescribed:
            def noslip(z: Any, zd: Any, u: Any, w: Any, t: float, i: int = i) -> Any:
                return _f(u, i)[2] * feet(w)[1][:2, i]

            rows.append(PathConstraint(noslip, 0.0, 0.0, f"noslip {leg}", where="collocation"))
    return rows


def _grid_rows(m: cen.CentroidalModel, ratios: bool = False, ends: tuple[float, ...] = ()
               ) -> list[PathConstraint]:
    """Between the collocation points: at every grid point t_k (where q = a_k, q' = b_k are
    plain variables), every foot above the ground and within the clearance law,
    h >= 0, K_CLEAR h -+ v_x, v_y >= 0 (5 rows per foot).

    Without them the feet shuffle: measured at N = 20 (al, 8 perturbed starts), every foot
    hopped 2-3 mm at one collocation point and dipped 1 mm below the ground between points,
    moving forward between the points where nothing is imposed. With v = 0 at both ends of an
    interval and |v| <= K_CLEAR h at its collocation points, a foot advances at most about
    K_CLEAR h_c (T / N)^2 per interval: travelling d needs a real lift.

    With ``ratios`` (ratios=1) the law is v_t = K_CLEAR h s_t here too, the ratios s_t
    being 8 extra controls (the grid rows see the control of the interval's first point;
    nothing else uses these entries, and the running cost's K_S term fixes the unused ones),
    so that a foot on the ground at a grid point has v_t = 0 as equalities (rows h >= 0 and
    2 equalities per foot).

    No rows at the grid points in ``ends`` (t = 0 and T of a non-periodic walk, where the
    state is fixed: standing, v = 0). There they hold identically, and they are not free
    rows: constant at t = 0 (fixed variables) and, at T, functions of q(T), q'(T) alone, which
    the terminal rows fix: linearly dependent equality rows (ratios) or active inequalities
    (the default). Ipopt then regularised the Hessian by up to 1e14 and drove its dual
    infeasibility to 1e6 even with a prescribed schedule (N = 10)."""

    def at_end(t: float) -> bool:
        return any(abs(float(t) - e) < 1e-12 for e in ends)

    def ratio_rows(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        if at_end(t):
            return ca.SX(0, 1)
        q, qd = z[:cen.NQ], zd[:cen.NQ]
        p, v = m.feet(q), m.feet_vel(q, qd)
        s = u[NU:NU + 8]
        return ca.vertcat(*(v[j, i] - K_CLEAR * p[2, i] * s[2 * i + j]
                            for i in range(4) for j in range(2)))

    def heights(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        return ca.SX(0, 1) if at_end(t) else m.feet(z[:cen.NQ])[2, :].T

    def rows(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        if at_end(t):
            return ca.SX(0, 1)
        q, qd = z[:cen.NQ], zd[:cen.NQ]
        p, v = m.feet(q), m.feet_vel(q, qd)
        out = []
        for i in range(4):
            hk = K_CLEAR * p[2, i]
            out += [p[2, i], hk - v[0, i], hk + v[0, i], hk - v[1, i], hk + v[1, i]]
        return ca.vertcat(*out)

    if ratios:
        return [PathConstraint(heights, 0.0, INF, "feet above the ground at the grid points",
                               where="grid"),
                PathConstraint(ratio_rows, 0.0, 0.0, "clearance at the grid points",
                               where="grid")]
    return [PathConstraint(rows, 0.0, INF, "feet at the grid points", where="grid")]


def _cost(feet: _Feet, q_ref: np.ndarray, h_grid: float, ratios: bool = False
          ) -> tuple[Any, Any]:
    qj_ref = ca.DM(q_ref[6:])

    def running(z: Any, zd: Any, u: Any, t: float) -> Any:
        c = (K_F * ca.sumsqr(u[cen.NQ:cen.NU]) + K_V * ca.sumsqr(zd[6:cen.NQ])
             + K_A * ca.sumsqr(u[:cen.NQ]) + K_Q * ca.sumsqr(z[6:cen.NQ] - qj_ref))
        return c + K_S * ca.sumsqr(u[NU:NU + 16]) if ratios else c

    def touchdown(z: Any, zd: Any, u: Any, w: Any, t: float) -> Any:
        v = feet(w)[1]
        td = h_grid * K_TD * sum(v[2, i] ** 2 / (1 + w[_H + i] / H_TD) for i in range(4))
        return td + h_grid * K_S * ca.sumsqr(w[_S:_S + 8]) if ratios else td

    return running, touchdown


def _bounds(r: Any, d: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.concatenate([r.lower, np.full(6, -INF)])
    hi = np.concatenate([r.upper, np.full(6, INF)])
    x_ref, y_ref = float(r.q_ref[0]), float(r.q_ref[1])
    lo[0], hi[0] = x_ref - BASE_MARGIN, x_ref + d + BASE_MARGIN
    lo[1], hi[1] = y_ref - BASE_MARGIN, y_ref + BASE_MARGIN
    return lo, hi


def _ends(ocp: OCP, z0: np.ndarray, d: float, periodic: int, anchor: Any = None) -> None:
    shift = np.zeros(cen.NZ)
    shift[0] = shift[cen.NQ] = d
    if periodic:
        x_ref = float(z0[0])

        def cycle(z0s: Any, zd0: Any, zT: Any, zdT: Any) -> Any:
            # with the momentum coupling c is anchored at t = 0 (com(q(0)) = c(0)) and then
            # integrates h_lin / m: c(T) - c(0) = d e_x would repeat q's cycle up to the
            # collocation error (nearly dependent rows), so only q closes the cycle
            nc = cen.NQ if anchor is not None else cen.NQ + 3
            rows = [zT[:nc] - z0s[:nc] - ca.DM(shift[:nc]), zdT - zd0, z0s[0] - x_ref,
                    z0s[cen.NQ + 3:]]
            if anchor is not None:
                rows.append(anchor(z0s[:cen.NQ]) - z0s[cen.NQ:cen.NQ + 3])
            return ca.vertcat(*rows)

        ocp.boundary_constraints.append(BoundaryConstraint(cycle, 0.0, 0.0, "gait cycle"))
    else:
        ocp.q0, ocp.v0 = z0, np.zeros(cen.NZ)
        goal = ca.DM((z0 + shift)[:cen.NQ])
        ocp.terminal_constraints.append(TerminalConstraint(
            lambda z, zd: z[:cen.NQ] - goal, 0.0, 0.0, "standing at d"))
        ocp.vT = np.zeros(cen.NZ)


@register_problem("quadruped-walk", "traj", params=PARAMS, tags=("locomotion", "contact"))
def quadruped_walk(d: float = 0.3, T: float = 1.0, N: int = 20, periodic: int = 0,
                   friction: str = "noslip", mu: float = 0.7, ratios: int = 0,
                   noslip_rows: int = 1, contacts: str = "", coupling: str = "momentum",
                   poly: str = "standard") -> ProblemDef:
    """HyQ walks d metres in T seconds, contacts chosen by the solver (complementarity)."""
    m = cen.model()
    r = m.robot
    sched = _schedule(contacts, 2 * N)
    z0 = cen.standing_state()
    lo, hi = _bounds(r, d)
    u_lb = np.concatenate([np.full(cen.NQ, -INF), np.tile([-INF, -INF, 0.0], 4),
                           np.full(3, -INF)])
    u_ub = np.concatenate([np.full(cen.NQ, INF), np.tile([INF, INF, F_MAX], 4), np.full(3, INF)])
    n_s = 8 if ratios else 0  # per foot (x, y) at the points; as many controls twice
    u_lb = np.concatenate([u_lb, -np.ones(2 * n_s)])
    u_ub = np.concatenate([u_ub, np.ones(2 * n_s)])
    u_guess = np.concatenate([np.zeros(cen.NQ), static_forces(m, z0[:cen.NQ]),
                              np.zeros(3 + 2 * n_s)])
    w_lb = np.concatenate([np.full(_H, -INF), np.zeros(4), -np.ones(n_s)])
    w_ub = np.concatenate([np.full(_H + 4, INF), np.ones(n_s)])
    w_guess = np.concatenate([z0[:cen.NQ], np.zeros(cen.NQ + 4 + n_s)])
    feet = _Feet(m)
    running, touchdown = _cost(feet, np.asarray(r.q_ref), T / N, bool(ratios))

    def dynamics(z: Any, zd: Any, u: Any) -> Any:  # linear: q'' = a, c'' = g (sum f - e_z),
        f = ca.reshape(u[cen.NQ:cen.NU], 3, 4)     # k'' = g tau
        return ca.vertcat(u[:cen.NQ], cen.GRAVITY * (ca.sum2(f) - ca.DM([0.0, 0.0, 1.0])),
                          cen.GRAVITY * u[TAU:TAU + 3])

    ocp = OCP(nq=cen.NZ, nu=NU + 2 * n_s, T=T, dynamics=dynamics, running_cost=running,
              point_cost=touchdown, q_lb=lo, q_ub=hi, state_bounds_at="grid", u_lb=u_lb,
              u_ub=u_ub, q_guess=z0, u_guess=u_guess, nw=NW_RATIO if ratios else NW, w_lb=w_lb,
              w_ub=w_ub, w_guess=w_guess,
              q_names=[*(f"q{j}" for j in range(cen.NQ)), "cx", "cy", "cz", "kx", "ky", "kz"],
              u_names=[*(f"a{j}" for j in range(cen.NQ)),
                       *(f"f{leg}_{ax}" for leg in LEGS for ax in "xyz"), "tau_x", "tau_y",
                       "tau_z", *(f"sg{leg}_{ax}" for leg in LEGS for ax in "xy"),
                       *(f"r{leg}_{ax}" for leg in LEGS for ax in "xy")][:NU + 2 * n_s],
              w_names=[*(f"qp{j}" for j in range(cen.NQ)), *(f"vp{j}" for j in range(cen.NQ)),
                       *(f"h{leg}" for leg in LEGS),
                       *(f"s{leg}_{ax}" for leg in LEGS for ax in "xy")][:NW + n_s])
    ocp.path_constraints += _model_rows(m, feet, coupling) + _foot_rows(
        feet, friction, mu, noslip_rows, bool(ratios), sched is not None)
    ocp.path_constraints += _grid_rows(m, bool(ratios), () if periodic else (0.0, T))
    if sched is None:
        for i, leg in enumerate(LEGS):
            ocp.complementarity.append(Complementarity(
                G=lambda z, zd, u, w, t, i=i: _f(u, i)[2],
                H=lambda z, zd, u, w, t, i=i: w[_H + i], name=f"contact {leg}"))
    _ends(ocp, z0, d, periodic, None if coupling == "full" else m.com)
    prob = transcribe(ocp, N, poly, name="quadruped-walk")
    if sched is not None:
        _impose_schedule(prob, sched, N)
    elif not periodic:
        _stand_at_the_ends(prob, N)
    return _finish(prob, r, d, T, N, periodic, friction, mu, sched)


def _stand_at_the_ends(prob: ProblemDef, N: int) -> None:
    """Feet on the ground (h = 0, bounds) at the first and last collocation points.

    The task starts and ends standing still; without this, the solver lifts two feet between
    t = 0 and the first point (and lands them after the last), so that the lift-off (touchdown)
    falls on that point with force and height both nearly zero: a degenerate pair at the
    boundary where the AL's penalty climbed to 1e8 without converging (N = 6, product-eq). Any
    foot may still lift at the second point, 0.0106 s -> 0.0394 s at N = 20 (all of them
    are free in between)."""
    from robobench.problems.collocation import layout_of

    lay = layout_of(prob)
    for p in (0, 2 * N - 1):
        for i in range(4):
            j = lay.w_idx[p][_H + i]
            prob.lbx[j] = prob.ubx[j] = prob.x0[j] = 0.0


def _impose_schedule(prob: ProblemDef, sched: np.ndarray, N: int) -> None:
    """Fixed contacts, by bounds: a stance point has h_i = 0, a swing point f_n,i = 0 (and
    h_i >= 0, the default bound)."""
    from robobench.problems.collocation import layout_of

    lay = layout_of(prob)
    for p in range(2 * N):
        k, half = lay.point_k[p], lay.point_half[p]
        for i in range(4):
            if sched[i, p]:
                j = lay.w_idx[p][_H + i]
            else:
                j = lay.u_idx[k][half][cen.NQ + 3 * i + 2]
            prob.lbx[j] = prob.ubx[j] = prob.x0[j] = 0.0


def _finish(prob: ProblemDef, r: Any, d: float, T: float, N: int, periodic: int,
            friction: str, mu: float, sched: np.ndarray | None) -> ProblemDef:
    prob.robot = r.name
    prob.info.update({"robot": r.name, "feet": list(r.feet), "legs": list(LEGS),
                      "mass": r.mass, "locomotion": {
                          "d": d, "T": T, "N": N, "periodic": periodic, "friction": friction,
                          "mu": mu if friction == "cone" else MU_NOSLIP,
                          "prescribed": None if sched is None else sched.astype(int).tolist(),
                          "nq": cen.NQ, "k_clear": K_CLEAR}})
    fixed = prob.lbx == prob.ubx
    lo = np.maximum(prob.x0 - START_RADIUS, prob.lbx)
    hi = np.minimum(prob.x0 + START_RADIUS, prob.ubx)
    lo[fixed], hi[fixed] = prob.lbx[fixed], prob.ubx[fixed]
    prob.start_lb, prob.start_ub = lo, hi
    return prob


__all__ = ["K_CLEAR", "LEGS", "quadruped_walk", "static_forces"]
