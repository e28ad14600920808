"""Judging a gait from a solution of ``quadruped-walk`` (not from the solver's word).

:func:`gait_metrics` is pure numpy on the feet's heights, horizontal positions and forces at
the collocation points (plus optional dense samples between them), so it can be tested on
hand-made trajectories; :func:`metrics_from_solution` rebuilds those arrays from a stored ``x``
with the problem's layout and the CasADi kinematics (no solver).

Vocabulary (per foot; forces in body weights m g, lengths in m):

- *stance* point: foot height <= STANCE_HEIGHT (1 mm); *swing* otherwise. A *lift-off* is a
  maximal run of swing points (on a gait cycle, ``periodic=1``, a run at the first point and
  one at the last are one lift-off); its *clearance* is the largest height in it (dense
  samples included). *Duty factor*: share of the points in stance.
- *slip*: within a stance run, the largest horizontal distance of the foot from where the run
  began (points and the dense samples between them).
- *penetration*: the deepest foot below the ground, at the points (``penetration``, where the
  pairs are imposed) and on the dense samples (``penetration_dense``, reported, not judged).
- *complementarity residual*: max over feet and points of min(f_n, h) (force in body weights).
- *friction-cone violation*: max(|f_x|, |f_y|) - mu f_n, positive part (the pyramid imposed).
- *footfall order*: the legs ordered by their first step (a swing run reaching the 2 cm
  clearance) time.
- *classification*, on the steps only (a hop of a few millimetres is a lift-off, not a step):
  feet whose steps overlap for more than half of the shorter run swing
  *together*. Only diagonal pairs together: ``trot``; only lateral pairs (LF-LH, RF-RH):
  ``pace``; only front and hind pairs (LF-RF, LH-RH): ``bound``; no two feet together and every
  foot lifts: ``walk``; anything else (or no lift-off): ``none``.

A run is a **gait** when it is solved and every foot lifts off at least once with clearance
>= GAIT_CLEARANCE (2 cm), slip <= GAIT_SLIP (5 mm) and penetration <= GAIT_PENETRATION (0.1 mm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

STANCE_HEIGHT = 1e-3
GAIT_CLEARANCE = 0.02
GAIT_SLIP = 5e-3
GAIT_PENETRATION = 1e-4
LEGS = ("LF", "RF", "LH", "RH")
_DIAGONAL = {frozenset({"LF", "RH"}), frozenset({"RF", "LH"})}
_LATERAL = {frozenset({"LF", "LH"}), frozenset({"RF", "RH"})}
_FRONT_HIND = {frozenset({"LF", "RF"}), frozenset({"LH", "RH"})}


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D mask as (first, last) indices, inclusive."""
    out: list[tuple[int, int]] = []
    start = None
    for i, v in enumerate(mask):
        if v and start is None:
            start = i
        elif not v and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(mask) - 1))
    return out


def _in_window(t_dense: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (t_dense >= t0 - 1e-12) & (t_dense <= t1 + 1e-12)


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> float:
    return max(0.0, min(a[1], b[1]) - max(a[0], b[0]))


def classify(swings: dict[str, list[tuple[float, float]]]) -> str:
    """walk / trot / pace / bound / none from each leg's swing intervals (module docstring)."""
    if not all(swings.get(leg) for leg in LEGS):
        return "none"
    together: set[frozenset[str]] = set()
    for i, a in enumerate(LEGS):
        for b in LEGS[i + 1:]:
            for sa in swings[a]:
                for sb in swings[b]:
                    short = min(sa[1] - sa[0], sb[1] - sb[0])
                    if short > 0 and _overlap(sa, sb) > 0.5 * short:
                        together.add(frozenset({a, b}))
    if not together:
        return "walk"
    for name, pairs in (("trot", _DIAGONAL), ("pace", _LATERAL), ("bound", _FRONT_HIND)):
        if together <= pairs:
            return name
    return "none"


def gait_metrics(t: np.ndarray, height: np.ndarray, xy: np.ndarray, force: np.ndarray,
                 mu: float, dense: dict[str, np.ndarray] | None = None,
                 periodic: bool = False) -> dict[str, Any]:
    """Gait metrics from the feet at the points.

    ``t`` (P,), ``height`` (P, 4), ``xy`` (P, 4, 2), ``force`` (P, 4, 3) in body weights, legs
    in LEGS order; ``dense`` optionally holds ``t`` (M,), ``height`` (M, 4), ``xy`` (M, 4, 2)
    sampled between the points. ``periodic``: the points are one gait cycle, so a swing at
    both the first and the last point is one lift-off that wraps round the cycle's end (its two
    parts stay apart in ``swings``, on [0, T]). Returns a JSON-able dict (module docstring).
    """
    t = np.asarray(t, float)
    height, xy, force = (np.asarray(a, float) for a in (height, xy, force))
    dt = dense or {"t": t, "height": height, "xy": xy}
    td, hd, xyd = (np.asarray(dt[k], float) for k in ("t", "height", "xy"))
    stance = height <= STANCE_HEIGHT
    fn = force[:, :, 2]
    out: dict[str, Any] = {
        "complementarity": float(np.max(np.minimum(np.maximum(fn, 0.0), np.maximum(height, 0.0)))),
        "penetration": float(max(0.0, -height.min())),
        "penetration_dense": float(max(0.0, -hd.min())),
        "friction_violation": float(max(0.0, np.max(np.abs(force[:, :, :2]).max(axis=2)
                                                       - mu * fn))),
    }
    slip, lifts, clearance, duty, first_lift = [], [], [], [], []
    swings: dict[str, list[tuple[float, float]]] = {}
    for i, leg in enumerate(LEGS):
        s_leg = 0.0
        for a, b in runs(stance[:, i]):
            win = _in_window(td, t[a], t[b])
            pts = np.vstack([xy[a:b + 1, i], xyd[win, i]])
            s_leg = max(s_leg, float(np.max(np.linalg.norm(pts - xy[a, i], axis=1))))
        sw = runs(~stance[:, i])
        clear = 0.0
        swings[leg] = []
        for a, b in sw:
            win = _in_window(td, t[a], t[b])
            top = float(max(height[a:b + 1, i].max(), hd[win, i].max() if win.any() else -np.inf))
            clear = max(clear, top)
            if top >= GAIT_CLEARANCE:  # a step; hops of a few mm do not make a gait class
                swings[leg].append((float(t[a]), float(t[b])))
        slip.append(s_leg)
        wraps = periodic and len(sw) >= 2 and sw[0][0] == 0 and sw[-1][1] == len(t) - 1
        lifts.append(len(sw) - int(wraps))
        clearance.append(clear)
        duty.append(float(stance[:, i].mean()))
        first_lift.append(swings[leg][0][0] if swings[leg] else np.inf)
    order = [LEGS[i] for i in np.argsort(first_lift, kind="stable") if np.isfinite(first_lift[i])]
    out.update(slip=float(max(slip)), slip_per_foot=slip, lift_offs=lifts,
               clearance=clearance, duty_factor=duty, footfall_order="-".join(order),
               swings=swings, gait_class=classify(swings),
               stance=stance.astype(int).T.tolist())
    out["steps_ok"] = bool(all(n >= 1 for n in lifts)
                           and all(c >= GAIT_CLEARANCE for c in clearance))
    out["gait_ok"] = bool(out["steps_ok"] and out["slip"] <= GAIT_SLIP
                          and out["penetration"] <= GAIT_PENETRATION)
    return out


def is_gait(metrics: dict[str, Any], solved: bool) -> bool:
    """The study's gait criterion: solved, and the geometric criteria of :func:`gait_metrics`."""
    return bool(solved and metrics.get("gait_ok", False))


def feet_along(definition: Any, x: np.ndarray, samples_per_interval: int = 10
               ) -> dict[str, np.ndarray]:
    """Feet, forces, base and dynamics residuals of a quadruped-walk solution, from ``x``.

    Keys: ``t``, ``height`` (P, 4), ``xy`` (P, 4, 2), ``force`` (P, 4, 3), ``dense`` (t,
    height, xy, feet (M, 4, 3), q (M, 18)), ``defect`` (max |z'' - F(z, z', u)| at the points),
    ``coupling`` (max |coupling rows|), ``joint_violation``.
    """
    import casadi as ca

    from robobench.problems import centroidal as cen
    from robobench.problems.collocation import layout_of

    m = cen.model()
    lay = layout_of(definition)
    x = np.asarray(x, float).reshape(-1)
    pts = lay.points(x)
    _, _, zdd = lay.state(x, pts["t"])
    P = pts["t"].size
    feet = np.array(m.feet.map(P)(pts["q"][:, :cen.NQ].T)).reshape(3, P, 4).transpose(1, 2, 0)
    z, zd, u = (ca.SX.sym(s, n) for s, n in (("z", cen.NZ), ("zd", cen.NZ), ("u", cen.NU)))
    resid = ca.Function("walk_resid", [z, zd, u], [m.dynamics(z, zd, u), m.coupling(z, zd)])
    dyn, cpl = resid.map(P)(pts["q"].T, pts["qd"].T, pts["u"][:, :cen.NU].T)
    tdn = np.linspace(0.0, lay.T, lay.N * samples_per_interval + 1)
    qd_dense, _, _ = lay.state(x, tdn)
    M = tdn.size
    fd = np.array(m.feet.map(M)(qd_dense[:, :cen.NQ].T)).reshape(3, M, 4).transpose(1, 2, 0)
    r = m.robot
    q = qd_dense[:, :cen.NQ]
    viol = np.maximum(np.maximum(r.lower[3:] - q[:, 3:], q[:, 3:] - r.upper[3:]), 0.0)
    return {"t": pts["t"], "height": feet[:, :, 2], "xy": feet[:, :, :2],
            "force": pts["u"][:, cen.NQ:cen.NU].reshape(P, 4, 3), "feet": feet,
            "dense": {"t": tdn, "height": fd[:, :, 2], "xy": fd[:, :, :2], "feet": fd, "q": q},
            "defect": float(np.max(np.abs(zdd.T - np.asarray(dyn)))),
            "coupling": float(np.max(np.abs(np.asarray(cpl)))),
            "joint_violation": float(viol.max())}


def metrics_from_solution(definition: Any, x: Any, solved: bool = True) -> dict[str, Any]:
    """:func:`gait_metrics` of a stored solution plus the dynamics and joint-limit residuals,
    and ``gait`` (the criterion, with ``solved``)."""
    if x is None or not np.all(np.isfinite(np.asarray(x, float))):
        return {}
    fa = feet_along(definition, np.asarray(x, float))
    mu = float(definition.info["locomotion"]["mu"])
    out = gait_metrics(fa["t"], fa["height"], fa["xy"], fa["force"], mu,
                       {k: fa["dense"][k] for k in ("t", "height", "xy")},
                       periodic=bool(definition.info["locomotion"].get("periodic")))
    out.update(defect=fa["defect"], coupling=fa["coupling"],
               joint_violation=fa["joint_violation"])
    out["gait"] = is_gait(out, solved)
    return out


def problem_metrics(nlp: Any, x: Any, solved: bool) -> str | None:
    """The run's ``problem_metrics`` store column: JSON of :func:`metrics_from_solution` for a
    ``locomotion`` problem (stance matrix and swing intervals included, so the report draws a
    gait diagram without recomputing it), None (a null) for every other problem or without a
    finite point. bench/worker.py's ``verification_fields`` calls it for every run; the
    report reads it and recomputes from the stored x only for rows that lack it (stores
    written before the column existed)."""
    import json

    d = getattr(nlp, "definition", nlp)
    if "locomotion" not in getattr(d, "info", {}):
        return None
    m = metrics_from_solution(d, x, solved)
    return json.dumps(m, default=float) if m else None


__all__ = ["GAIT_CLEARANCE", "GAIT_PENETRATION", "GAIT_SLIP", "STANCE_HEIGHT", "classify",
           "feet_along", "gait_metrics", "is_gait", "metrics_from_solution", "problem_metrics",
           "runs"]
