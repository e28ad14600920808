"""Report sections drawn from stored solutions: trajectories, robot postures, scaling, validation.

Everything here is rebuilt from the store: a run's solution ``x`` (``Store.runs(heavy=True)``)
and its problem id, whose builder gives the :class:`~robobench.nlp.ProblemDef` (layout of the
collocation, variable blocks, contact planes, targets). Building a definition only creates
CasADi expressions; no NLP is compiled and no solver is run, so the report stays a pure reader
of the store (DESIGN.md: data flows one way).

Sections registered on import (build.py imports this module when it exists):

- ``trajectories`` (replaces build.py's placeholder): the study's Figs 4.3/4.4/4.6/4.7 for the
  contact motions (arm-two-walls, arm-pick-place) and arm-reach: end-effector x, y, z and the
  contact normal forces against time, and a 3D stick figure of the arm at the contact instants
  with the contact planes. One figure set per (problem, solver config), at most
  :data:`MAX_SETS`; a table lists every group with the run key of its representative so that
  ``robobench plot KEY`` draws any of them.
- ``robots``: postures of inverse-geometry solutions (arm-ig with its target point; HyQ on the
  ground plane, feet marked, and for quadruped-ig-mpcc the chosen contact forces as arrows).
- ``scaling``: wall time, iterations and time per iteration against the number of collocation
  intervals N (log-log), with fitted slopes: how the cost of an iteration grows with N.
- ``validation``: the study's claim C7 on the smooth trajectory problems: every solver reaches
  the same optimum to :data:`AGREE_RTOL` relative.

The drawing functions (:func:`trajectory_figure`, :func:`posture_figure`) are shared with
``robobench plot`` (runplot.py).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter

from robobench.nlp import ProblemDef
from robobench.report import figures as F
from robobench.report import tables as T
from robobench.report.build import ReportContext, register_section

#: trajectory problems drawn in the "trajectories" section (contact motions first)
TRAJECTORY_PROBLEMS = ("arm-two-walls", "arm-pick-place", "arm-reach")
#: posture problems drawn in the "robots" section
POSTURE_PROBLEMS = ("arm-ig", "quadruped-ig", "quadruped-ig-mpcc")
#: problems of the validation claim C7 (smooth, one optimum every solver should find)
VALIDATION_PROBLEMS = ("block-1d", "cartpole-swingup", "arm-reach")
#: problems whose runs at several N enter the scaling section even outside the "scaling" study
SCALING_PROBLEMS = ("arm-reach", "arm-two-walls")
#: at most this many trajectory figure sets (each is a tall figure: the page stays readable)
MAX_SETS = 8
#: at most this many postures per posture problem
MAX_POSTURES = 4
#: relative agreement of the objective claimed by the study (claim C7)
AGREE_RTOL = 1e-6
#: length of a force arrow per body weight (m): forces of quadruped-ig-mpcc are in units of m g
FORCE_ARROW = 0.5
#: a foot lower than this (m) is drawn as touching the ground
GROUND_TOL = 1e-4
_PLANE_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#17becf")
_AXES = ("x", "y", "z")


# ---------------------------------------------------------------------------- problem data
@functools.lru_cache(maxsize=32)
def definition(problem_id: str) -> ProblemDef:
    """The ProblemDef of a stored problem id (expressions only: nothing is compiled).

    Cached because a report draws several runs of one problem and building a robot problem
    differentiates nothing but still walks the kinematic tree symbolically.
    """
    from robobench.problems.registry import parse_problem_id

    spec, params, canon = parse_problem_id(problem_id)
    d = spec.builder(**params)
    d.params = dict(params)
    d.name = canon
    d.family = spec.family
    return d


def _definition_or_none(problem_id: str) -> ProblemDef | None:
    """definition(), or None for an id the registry no longer accepts (a store outlives
    renamed problems and parameters; one such id must not cost the whole section)."""
    from robobench.errors import BadInput

    try:
        return definition(problem_id)
    except (BadInput, ValueError):
        return None


def _robot(name: str) -> Any:
    from robobench.problems.robots import load_robot

    return load_robot(name)


def solution(run: Mapping[str, Any]) -> np.ndarray | None:
    """The stored x of a run as a float array, or None (error runs store none)."""
    x = run.get("x")
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    arr = np.asarray(x, dtype=float).reshape(-1)
    return arr if arr.size and np.all(np.isfinite(arr)) else None


def problem_param(problem_id: str, name: str) -> str | None:
    """A parameter's value as spelled in a canonical problem id (no registry needed)."""
    m = re.search(rf"(?:^|[:,]){re.escape(name)}=([^,]*)", problem_id)
    return m.group(1) if m else None


def _without_param(problem_id: str, name: str) -> str:
    head, _, rest = problem_id.partition(":")
    kept = [p for p in rest.split(",") if p and not p.startswith(f"{name}=")]
    return head + (":" + ",".join(kept) if kept else "")


def _short_problem(problem_id: str, drop: Sequence[str] = ("poly=standard", "robot=lwr4",
                                                          "friction=none", "T=2.0", "T=1.0",
                                                          "force=10.0")) -> str:
    """The id without parameters at their usual values, for titles."""
    head, _, rest = problem_id.partition(":")
    kept = [p for p in rest.split(",") if p and p not in drop]
    return head + (":" + ",".join(kept) if kept else "")


def config_of(run: Mapping[str, Any]) -> str:
    """The config label of a run: the report's ``config`` column, else solver[options]."""
    cfg = run.get("config")
    if isinstance(cfg, str) and cfg:
        return cfg
    from robobench.report.profiles import parse_options

    opts = parse_options(run.get("solver_options"))
    inner = ",".join(f"{k}={v}" for k, v in sorted(opts.items()))
    return f"{run.get('solver', '')}[{inner}]" if inner else str(run.get("solver", ""))


def run_summary(run: Mapping[str, Any]) -> str:
    """'ipopt: converged (solved), f = 0.86, 74 gradients, 122 ms' for captions and titles."""
    solved = bool(run.get("solved"))
    verdict = "solved" if solved else f"not solved: {run.get('verify_reason') or '—'}"
    n_grad = run.get("n_grad")
    ng = "—" if n_grad is None or not np.isfinite(float(n_grad)) else f"{int(n_grad)}"
    f = run.get("f")
    fs = "—" if f is None or not np.isfinite(float(f)) else f"{float(f):.6g}"
    return (f"{config_of(run)}: status {run.get('status', '')} ({verdict}), f = {fs}, "
            f"{ng} gradient evaluations, {T.fmt_time(float(run.get('wall_time') or np.nan))}")


# ---------------------------------------------------------------------------- 3D helpers
def robot_points(robot: Any, q: np.ndarray) -> np.ndarray:
    """3 x K stick-figure points (Robot.joint_positions) at posture q."""
    return np.asarray(robot.joint_positions()(np.asarray(q, float)), dtype=float)


def draw_stick(ax: Any, robot: Any, q: np.ndarray, color: str, *, lw: float = 2.4,
               alpha: float = 1.0, ls: str = "-", label: str | None = None) -> np.ndarray:
    """The robot's stick figure at q on a 3D axis; returns its points (3 x K).

    A legged robot's trunk is drawn as the polygon through its hips (the base's children,
    ordered by angle) so that the body reads as a body and not as a star of segments.
    """
    P = robot_points(robot, q)
    nj = int(robot.model.njoints)
    segs = robot.stick_segments()
    hips = [b for a, b in segs if a == 1 and b < nj] if robot.feet else []
    drawn = [s for s in segs if s[1] not in hips]
    for i, (a, b) in enumerate(drawn):
        ax.plot(*zip(P[:, a], P[:, b], strict=True), color=color, lw=lw, alpha=alpha, ls=ls,
                label=label if i == 0 else None, solid_capstyle="round")
    if hips:
        c = P[:2, 1]
        hips.sort(key=lambda j: math.atan2(P[1, j] - c[1], P[0, j] - c[0]))
        ring = [*hips, hips[0]]
        ax.plot(P[0, ring], P[1, ring], P[2, ring], color=color, lw=lw, alpha=alpha, ls=ls)
    ax.scatter(P[0, 1:nj], P[1, 1:nj], P[2, 1:nj], s=9, color=color, alpha=alpha,
               depthshade=False)
    if not robot.feet:  # the fixed base of an arm: where the world frame is
        ax.scatter([P[0, 0]], [P[1, 0]], [P[2, 0]], marker="s", s=40, color="#333333",
                   depthshade=False)
    return P


def plane_patch(ax: Any, point: Sequence[float], normal: Sequence[float], lo: np.ndarray,
                hi: np.ndarray, color: str, label: str = "") -> None:
    """A translucent rectangle of the plane n·(p - point) = 0 covering the box [lo, hi]
    in its two tangent directions (the contact surface of a trajectory problem)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    centre = 0.5 * (lo + hi)
    centre = centre - ((centre - np.asarray(point, float)) @ n) * n
    half = 0.5 * (hi - lo)
    e1, e2 = float(np.abs(t1) @ half), float(np.abs(t2) @ half)
    corners = [centre + s1 * e1 * t1 + s2 * e2 * t2
               for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    ax.add_collection3d(Poly3DCollection([corners], facecolor=color, edgecolor=color,
                                         alpha=0.16, linewidths=0.8))
    if label:
        tip = corners[2]
        ax.text(tip[0], tip[1], tip[2], label, color=color, fontsize=8)


def bounds(points: Sequence[np.ndarray], pad: float = 0.08, floor: float = 0.15
           ) -> tuple[np.ndarray, np.ndarray]:
    """Box around 3 x K point sets, padded, each side at least ``floor`` long."""
    P = np.hstack([np.asarray(p, float).reshape(3, -1) for p in points])
    lo, hi = P.min(axis=1) - pad, P.max(axis=1) + pad
    short = hi - lo < floor
    mid = 0.5 * (lo + hi)
    lo[short], hi[short] = mid[short] - floor / 2, mid[short] + floor / 2
    return lo, hi


def set_box(ax: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Limits [lo, hi] with equal units on the three axes (a robot keeps its proportions)."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=0.9)  # room for the z label
    ax.set_xlabel("x (m)", fontsize=8, labelpad=-2)
    ax.set_ylabel("y (m)", fontsize=8, labelpad=-2)
    ax.set_zlabel("z (m)", fontsize=8, labelpad=-2)
    ax.tick_params(labelsize=7, pad=0)
    ax.zaxis.set_rotate_label(False)
    ax.locator_params(nbins=4)  # fewer ticks: a 3D axis costs most of a figure's drawing


def _view_from(normals: Sequence[Sequence[float]]) -> float:
    """Azimuth looking at the contact planes from their free side (walls behind the arm)."""
    xy = np.sum([np.asarray(n, float)[:2] for n in normals], axis=0) if normals else None
    if xy is None or np.linalg.norm(xy) < 1e-9:
        return -60.0
    return math.degrees(math.atan2(xy[1], xy[0]))


# ---------------------------------------------------------------------------- trajectories
def contact_instants(d: ProblemDef) -> list[tuple[float, str]]:
    """(time, label) of the start, each prescribed contact and the end, merged when equal;
    with only two distinct instants (no contact between start and end: arm-reach,
    arm-pick-place) also the middle of the motion, so that the figure shows the arm moving."""
    from robobench.problems.collocation import layout_of

    T_end = float(layout_of(d).T)
    marks: list[tuple[float, str]] = [(0.0, "start")]
    for name, times in (d.info.get("contact_times") or {}).items():
        for t in np.atleast_1d(np.asarray(times, float)):
            marks.append((float(t), name))
    marks.append((T_end, "end"))
    merged: dict[float, list[str]] = {}
    for t, lab in marks:
        key = next((k for k in merged if abs(k - t) <= 1e-9 * max(1.0, T_end)), t)
        merged.setdefault(key, [])
        if lab not in merged[key]:
            merged[key].append(lab)
    if len(merged) <= 2:
        merged.setdefault(T_end / 2, ["middle"])
    return [(t, ", ".join(labs)) for t, labs in sorted(merged.items())]


def prescribed_times(d: ProblemDef) -> list[tuple[float, str]]:
    """(time, contact name) of the prescribed contacts only."""
    out = []
    for name, times in (d.info.get("contact_times") or {}).items():
        out += [(float(t), name) for t in np.atleast_1d(np.asarray(times, float))]
    return sorted(out)


def trajectory_figure(run: Mapping[str, Any], d: ProblemDef, title: str = "") -> Figure | None:
    """The study's Figs 4.3/4.4/4.6/4.7 for one stored solution of an arm trajectory problem.

    Left column: end-effector x, y, z against time (line: the cubic trajectory rebuilt from x;
    dots: collocation points; squares: grid points), the contact planes as dotted levels of
    the coordinate they fix, and the normal force of each contact at the points; prescribed
    contact times dashed. Right: the arm at the contact instants (and start and end) with the
    end-effector path and the contact planes as translucent patches. None without a usable x.
    """
    from robobench.problems.collocation import layout_of
    from robobench.problems.trajectory import trajectory_from_solution

    x = solution(run)
    if x is None or "robot" not in d.info or x.size != d.x.numel():
        return None
    tr = trajectory_from_solution(d, x)
    robot = _robot(d.info["robot"])
    contacts = list(tr.get("contacts") or [])
    presc = prescribed_times(d)
    has_forces = bool(contacts)
    rows = 4 if has_forces else 3
    fig = F.new_figure(F.WIDTH, 2.0 * rows + 0.9)
    gs = fig.add_gridspec(rows, 2, width_ratios=[1.0, 1.05])
    axes = [fig.add_subplot(gs[i, 0]) for i in range(rows)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    t, ee, tp, eep = tr["t"], tr["ee_pos"], tr["t_points"], tr["ee_points"]
    coll = np.asarray(tr["kind_points"]) == "collocation"
    target = d.info.get("target") if d.name.startswith("arm-reach") else None
    place = d.info.get("place") if d.name.startswith("arm-pick-place") else None
    for i, ax in enumerate(axes[:3]):
        ax.plot(t, ee[:, i], color="#1f77b4", lw=1.6, label="trajectory")
        ax.plot(tp[coll], eep[coll, i], "o", ms=3.5, color="#1f77b4", label="collocation points")
        if (~coll).any():
            ax.plot(tp[~coll], eep[~coll, i], "s", ms=3.5, mfc="white", color="#1f77b4",
                    label="grid points")
        for k, c in enumerate(contacts):
            n = np.asarray(c["normal"], float)
            if abs(abs(n[i]) - 1.0) < 1e-12:
                ax.axhline(c["point"][i], color=_PLANE_COLORS[k % 4], ls=":", lw=1.2,
                           label=f"{c['name']} plane")
        if target is not None:
            ax.plot([t[-1]], [target[i]], "*", ms=11, color="#d62728", label="target")
        if place is not None and i < 2:
            ax.plot([t[-1]], [place[i]], "*", ms=11, color="#d62728", label="place target")
        ax.set_ylabel(f"end effector {_AXES[i]} (m)", fontsize=8)
    if has_forces:
        ax = axes[3]
        for k, c in enumerate(contacts):
            f = np.asarray(tr["forces"][c["name"]], float)
            col = _PLANE_COLORS[k % 4]
            ax.plot(tp, f, "-", lw=1.0, color=col, alpha=0.6)
            ax.plot(tp[coll], f[coll], "o", ms=3.5, color=col, label=f"force {c['name']}")
            if (~coll).any():
                ax.plot(tp[~coll], f[~coll], "s", ms=3.5, mfc="white", color=col)
        ax.set_ylabel("normal force (N)", fontsize=8)
    for ax in axes:
        for tc, _ in presc:
            ax.axvline(tc, color="#555555", ls="--", lw=0.9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    for tc, name in presc:
        axes[0].annotate(name, (tc, 1.0), xycoords=axes[0].get_xaxis_transform(),
                         xytext=(0, 2), textcoords="offset points", ha="center", va="bottom",
                         fontsize=7, color="#555555")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("time (s)", fontsize=8)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if presc:
        handles.append(Line2D([], [], color="#555555", ls="--", lw=0.9))
        labels.append("prescribed contact time")

    ax3 = fig.add_subplot(gs[:, 1], projection="3d")
    lay = layout_of(d)
    instants = contact_instants(d)
    q_inst, _, _ = lay.state(x, np.array([ti for ti, _ in instants]))
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    pts = [ee.T, eep.T]
    for j, ((ti, lab), q) in enumerate(zip(instants, q_inst, strict=True)):
        col = F._hex(cmap(0.15 + 0.7 * j / max(1, len(instants) - 1)))
        pts.append(draw_stick(ax3, robot, q, col, alpha=0.95, label=f"t = {ti:.3g} s ({lab})"))
    ax3.plot(ee[:, 0], ee[:, 1], ee[:, 2], color="#1f77b4", lw=1.2, alpha=0.8,
             label="end-effector path")
    ax3.scatter(eep[coll, 0], eep[coll, 1], eep[coll, 2], s=6, color="#1f77b4",
                depthshade=False)
    lo, hi = bounds(pts)
    for k, c in enumerate(contacts):
        plane_patch(ax3, c["point"], c["normal"], lo, hi, _PLANE_COLORS[k % 4], c["name"])
    if target is not None:
        ax3.scatter(*np.asarray(target)[:, None], marker="*", s=90, color="#d62728",
                    depthshade=False, label="target")
    set_box(ax3, lo, hi)
    ax3.view_init(elev=22, azim=_view_from([c["normal"] for c in contacts]))
    ax3.legend(loc="upper left", fontsize=7, frameon=False)
    fig.legend(handles, labels, loc="outside lower center", ncols=min(6, len(labels)),
               fontsize=7.5, frameon=False)
    if title:
        fig.suptitle(title, fontsize=9.5)
    return fig


# ---------------------------------------------------------------------------- postures
def _posture_q(d: ProblemDef, x: np.ndarray, nq: int) -> np.ndarray:
    blocks = d.var_blocks or {}
    if "y" in blocks:
        return x[np.asarray(blocks["y"], dtype=np.int64)]
    return x[:nq]


def draw_posture(ax: Any, run: Mapping[str, Any], d: ProblemDef, title: str = "") -> bool:
    """One IG solution on a 3D axis: the reference posture faint, the solution in colour,
    the target point; for HyQ the ground, the feet (filled on the ground, hollow in the air)
    and, for quadruped-ig-mpcc, the normal forces as vertical arrows (FORCE_ARROW m per body
    weight). False when the run has no usable x."""
    x = solution(run)
    robot_name = d.robot or d.info.get("robot") or ""
    if x is None or not robot_name or x.size != d.x.numel():
        return False
    robot = _robot(robot_name)
    q = _posture_q(d, x, robot.nq)
    ref = draw_stick(ax, robot, np.asarray(robot.q_ref, float), "#aaaaaa", lw=1.4, alpha=0.7,
                     ls="--", label="reference posture")
    P = draw_stick(ax, robot, q, "#1f77b4", label="solution")
    pts = [ref, P]
    target = d.info.get("target")
    if target is not None:
        tgt = np.asarray(target, float)
        ax.scatter(*tgt[:, None], marker="*", s=110, color="#d62728", depthshade=False,
                   label="target", zorder=5)
        pts.append(tgt[:, None])
    if robot.feet:
        nj = int(robot.model.njoints)
        feet = P[:, nj:nj + len(robot.feet)]
        forces = None
        if "f" in (d.var_blocks or {}):
            forces = x[np.asarray(d.var_blocks["f"], dtype=np.int64)]
            tops = feet.copy()
            tops[2] = feet[2] + FORCE_ARROW * np.maximum(forces, 0.0)
            pts.append(tops)
        lo, hi = bounds(pts, pad=0.12)
        lo[2] = min(lo[2], -0.02)
        plane_patch(ax, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), lo, hi, "#8c564b")
        on = np.abs(feet[2]) <= GROUND_TOL
        ax.scatter(feet[0, on], feet[1, on], feet[2, on], s=36, color="#2ca02c",
                   depthshade=False, label="foot on the ground")
        ax.scatter(feet[0, ~on], feet[1, ~on], feet[2, ~on], s=36, facecolors="white",
                   edgecolors="#2ca02c", depthshade=False, label="foot in the air")
        for k, foot in enumerate(robot.feet):
            label = foot.replace("_foot", "").upper()
            if forces is not None:
                f = max(float(forces[k]), 0.0)  # -1e-12 would print as -0.00
                if f > 1e-6:
                    ax.quiver(feet[0, k], feet[1, k], feet[2, k], 0.0, 0.0, FORCE_ARROW * f,
                              color="#ff7f0e", arrow_length_ratio=0.2, lw=1.8)
                label += f" {f:.2f} mg"
            ax.text(feet[0, k], feet[1, k], feet[2, k] - 0.06, label, fontsize=7,
                    ha="center")
        if forces is not None:
            ax.plot([], [], color="#ff7f0e", lw=1.8, label="normal force")
        ax.view_init(elev=18, azim=-60)
    else:
        lo, hi = bounds(pts)
        ax.view_init(elev=20, azim=-60)
    set_box(ax, lo, hi)
    if title:
        ax.set_title(title, fontsize=8)
    return True


def posture_figure(runs: Sequence[Mapping[str, Any]], defs: Sequence[ProblemDef],
                   titles: Sequence[str]) -> Figure | None:
    """A row (or grid) of 3D posture panels, one per run; None if none could be drawn."""
    items = [(r, d, t) for r, d, t in zip(runs, defs, titles, strict=True)
             if solution(r) is not None]
    if not items:
        return None
    n = len(items)
    ncols = min(n, 2 if n == 4 else 3)
    nrows = math.ceil(n / ncols)
    width = F.WIDTH if n > 1 else F.WIDTH * 0.62
    fig = F.new_figure(width, 4.4 * nrows + 0.5)
    drawn = 0
    handles: dict[str, Any] = {}
    for i, (r, d, t) in enumerate(items):
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="3d")
        if draw_posture(ax, r, d, t):
            drawn += 1
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
    if not drawn:
        return None
    fig.legend(list(handles.values()), list(handles), loc="outside lower center",
               ncols=min(6 if n > 1 else 3, len(handles)), fontsize=8, frameon=False)
    return fig


# ---------------------------------------------------------------------------- selection
def representative(group: pd.DataFrame) -> pd.Series:
    """The run that stands for a group: the solved run with the lowest f, else the most
    feasible run (lowest inf_pr, then f) among those with a solution."""
    with_x = group[[solution(r) is not None for r in group.to_dict("records")]]
    pool = with_x if len(with_x) else group
    solved = pool[pool["solved"]]
    if len(solved):
        return solved.sort_values(["f", "run_key"], na_position="last").iloc[0]
    inf = pd.to_numeric(pool.get("inf_pr"), errors="coerce").fillna(np.inf)
    order = pool.assign(_inf=inf).sort_values(["_inf", "f", "run_key"], na_position="last")
    return order.drop(columns="_inf").iloc[0]


def _round_robin(keys: Sequence[tuple[str, str]], limit: int) -> list[tuple[str, str]]:
    """(problem, config) pairs, at most ``limit``, taking every problem's first config before
    any problem's second, so that a store with many configs still shows every problem."""
    by_problem: dict[str, list[tuple[str, str]]] = {}
    for k in keys:
        by_problem.setdefault(k[0], []).append(k)
    out: list[tuple[str, str]] = []
    level = 0
    while len(out) < limit and any(level < len(v) for v in by_problem.values()):
        for v in by_problem.values():
            if level < len(v) and len(out) < limit:
                out.append(v[level])
        level += 1
    return out


def _n_of(problem_id: str) -> float:
    v = problem_param(problem_id, "N")
    try:
        return float(v) if v is not None else math.inf
    except ValueError:
        return math.inf


def _with_x(ctx: ReportContext, df: pd.DataFrame) -> pd.DataFrame:
    """The normalised rows of ``df`` with the stored x attached (read once per report)."""
    heavy = ctx.runs_heavy()[["run_key", "x"]]
    return df.merge(heavy, on="run_key", how="left")


# ---------------------------------------------------------------------------- sections
def section_trajectories(ctx: ReportContext) -> str | None:
    """Figs 4.3/4.4/4.6/4.7: one figure set per (problem, config), representatives only."""
    r = ctx.runs
    # a disturbed cost is another problem: its f is not comparable with the others'
    df = r[r["problem_name"].isin(TRAJECTORY_PROBLEMS) & (r["disturbance"] == 0)]
    if df.empty:
        return None
    df = _with_x(ctx, df)
    rank = {p: i for i, p in enumerate(TRAJECTORY_PROBLEMS)}
    groups = {k: g for k, g in df.groupby(["problem", "config"], sort=False)}
    order = sorted(groups, key=lambda k: (rank[groups[k]["problem_name"].iloc[0]],
                                          _n_of(k[0]), k[0], not groups[k]["solved"].any(),
                                          k[1]))
    shown = _round_robin(order, MAX_SETS)
    parts: list[str] = []
    rows = []
    for key in order:
        g = groups[key]
        rep = representative(g)
        rows.append((key[0], key[1], f"{int(g['solved'].sum())}/{len(g)}", rep["run_key"],
                     rep["status"], "yes" if rep["solved"] else "no", T.fmt_num(rep["f"]),
                     T.fmt_count(rep["n_grad"]), T.fmt_time(rep["wall_time"]),
                     "yes" if key in shown else ""))
    for key in shown:
        g = groups[key]
        rep = representative(g).to_dict()
        d = _definition_or_none(key[0])
        if d is None:
            parts.append(ctx.nodata(f"{key[0]}: the problem id no longer builds (renamed "
                                    f"problem or parameter), so its runs cannot be drawn."))
            continue
        title = f"{_short_problem(key[0])} — {run_summary(rep)}"
        fig = trajectory_figure(rep, d, title)
        if len(g) == 1:
            pick = "the only run of this problem and config"
        else:
            pick = ("the solved run with the lowest f" if rep["solved"]
                    else "no run solved: the most feasible run")
            pick += (f" of the {len(g)} runs of this problem and config "
                     f"({int(g['solved'].sum())} solved)")
        cap = (f"{_short_problem(key[0])}, {run_summary(rep)}; run {rep['run_key']} "
               f"({rep['start']} start, seed {rep['seed']}), {pick}. Left: end-effector "
               f"x, y, z against time (line: the cubic trajectory rebuilt from the stored x; "
               f"dots: collocation points; squares: grid points; dotted: contact planes"
               f"{'; star: target' if key[0].startswith(('arm-reach', 'arm-pick')) else ''})"
               f"{' and the contact normal forces at the points' if d.info.get('contacts') else ''}"
               f", prescribed contact times dashed. Right: the arm at "
               f"{', '.join(f'{t:.3g} s ({lab})' for t, lab in contact_instants(d))}, the "
               f"end-effector path and the contact planes.")
        parts.append(ctx.figure(fig, f"trajectory-{_short_problem(key[0])}-{key[1]}", cap, 1))
    table = pd.DataFrame(rows, columns=["problem", "config", "solved", "shown run",
                                        "status", "run solved", "f", "n_grad", "time",
                                        "drawn"])
    intro = ctx.note(f"{len(order)} (problem, config) groups of trajectory problems; "
                     f"{len(shown)} drawn (at most {MAX_SETS}: every problem's first config "
                     f"before any second). 'robobench plot RUN_KEY' draws any run of the "
                     f"table.")
    return intro + "".join(parts) + ctx.table(
        table, "Trajectory problems: the representative run of each (problem, config) group "
        "(the solved run with the lowest f, else the most feasible).",
        csv_name="trajectory-runs")


def _posture_picks(df: pd.DataFrame, limit: int) -> list[pd.Series]:
    """Up to ``limit`` runs: solved ones first, spread over problem ids, then contact modes
    and configs (the interesting differences between postures)."""
    ok = df[df["solved"]]
    pool = ok if len(ok) else df
    pool = pool.sort_values(["problem", "contact_mode", "config", "f", "run_key"])
    firsts = pool.drop_duplicates(["problem", "contact_mode", "config"])
    chosen = {k for _, k in _round_robin(list(zip(firsts["problem"], firsts["run_key"],
                                                  strict=True)), limit)}
    return [r for _, r in firsts.iterrows() if r["run_key"] in chosen]


def section_robots(ctx: ReportContext) -> str | None:
    """3D postures of IG solutions rebuilt from the stored x (arm-ig, HyQ with and without
    complementarity contacts)."""
    df = ctx.runs[ctx.runs["problem_name"].isin(POSTURE_PROBLEMS)]
    if df.empty:
        return None
    df = _with_x(ctx, df)
    df = df[[solution(r) is not None for r in df.to_dict("records")]]
    if df.empty:
        return None
    parts = []
    for name in POSTURE_PROBLEMS:
        sub = df[df["problem_name"] == name]
        if sub.empty:
            continue
        picks = _posture_picks(sub, MAX_POSTURES if name == "arm-ig" else 3)
        picks = [p for p in picks if _definition_or_none(p["problem"]) is not None]
        if not picks:
            parts.append(ctx.nodata(f"{name}: no stored problem id builds any more."))
            continue
        defs = [definition(p["problem"]) for p in picks]
        titles = []
        for p in picks:
            mode = f", mode {p['contact_mode']}" if p["contact_mode"] else ""
            solved = "solved" if p["solved"] else "NOT solved"
            titles.append(f"{_short_problem(p['problem'])}\n{p['config']} ({p['start']}), "
                          f"{solved}, f = {T.fmt_num(p['f'])}{mode}")
        fig = posture_figure([p.to_dict() for p in picks], defs, titles)
        n_ok = int(sub["solved"].sum())
        what = {
            "arm-ig": "the arm at the solution (solid) and at its reference posture (dashed), "
                      "the target point of the tool frame as a red star",
            "quadruped-ig": "HyQ at the solution (solid) and at its reference posture "
                            "(dashed) on the ground plane, the left front foot's target as a "
                            "red star, feet filled on the ground and hollow in the air",
            "quadruped-ig-mpcc": f"HyQ at the solution with the contacts the solver chose: "
                                 f"feet filled on the ground and hollow in the air, normal "
                                 f"forces as orange arrows ({FORCE_ARROW} m per body weight "
                                 f"m g, labelled in m g), the left front foot's target as a "
                                 f"red star, the reference posture dashed; the contact mode "
                                 f"labels the feet LF RF LH RH (G: in the air, H: loaded, B: "
                                 f"on the ground carrying nothing)",
        }[name]
        cap = (f"{name}: {what}. {len(picks)} run{'s' if len(picks) != 1 else ''} shown "
               f"({'solved runs' if n_ok else 'no run solved: unsolved runs'}, spread over "
               f"problem instances, contact modes and configs) of {len(sub)} stored with a "
               f"solution ({n_ok} solved). Postures are rebuilt from the stored x.")
        parts.append(ctx.figure(fig, f"robots-{name}", cap, len(picks)))
    return "".join(parts) or None


def _slope_text(s: float) -> str:
    """A slope to two decimals ('0.00', not '6.37e-16', for a flat line)."""
    return "—" if not np.isfinite(s) else f"{s + 0.0:.2f}".replace("-0.00", "0.00")


def _fit_slope(ns: np.ndarray, vals: np.ndarray) -> float:
    """Least-squares slope of log(value) against log(N) (NaN with fewer than two points)."""
    ok = np.isfinite(ns) & np.isfinite(vals) & (ns > 0) & (vals > 0)
    if np.unique(ns[ok]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(ns[ok]), np.log(vals[ok]), 1)[0])


def scaling_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (problem without N, formulation, config) and N: run counts and the medians of wall
    time, iterations (AL: inner iterations, the ones that cost a linear solve) and time per
    iteration over solved runs (over all runs where none is solved, flagged)."""
    rows = []
    for (base, form, cfg, n), g in df.groupby(["base", "formulation", "config", "N"]):
        ok = g[g["solved"]]
        use = ok if len(ok) else g
        rows.append((base, form, cfg, n, int(len(ok)), int(len(g)), bool(len(ok)),
                     float(use["wall_time"].median()), float(use["iters"].median()),
                     float((use["wall_time"] / use["iters"]).median())))
    return pd.DataFrame(rows, columns=["problem", "formulation", "config", "N", "solved",
                                       "runs", "from_solved", "wall_time", "iterations",
                                       "time_per_iteration"])


def section_scaling(ctx: ReportContext) -> str | None:
    """Cost against the number of collocation intervals N, log-log, with fitted slopes."""
    r = ctx.runs
    df = r[((r["study"] == "scaling") | r["problem_name"].isin(SCALING_PROBLEMS))
           & (r["start"] != "warm")].copy()
    df["N"] = [_n_of(p) for p in df["problem"]]
    df = df[np.isfinite(df["N"])]
    if df.empty:
        return None
    df["base"] = [_without_param(p, "N") for p in df["problem"]]
    inner = pd.to_numeric(df["inner_iterations"], errors="coerce").fillna(0.0)
    df["iters"] = np.where(inner > 0, inner, df["iterations"]).astype(float)
    df.loc[df["iters"] <= 0, "iters"] = np.nan
    counts = df.groupby(["base", "formulation", "config"])["N"].nunique()
    keep = counts[counts >= 2].index
    df = df.set_index(["base", "formulation", "config"]).loc[keep].reset_index()
    if df.empty:
        return None
    tab = scaling_table(df)
    groups = list(tab.groupby(["problem", "formulation", "config"], sort=True))
    multi_form = tab["formulation"].nunique() > 1
    bases = sorted(tab["problem"].unique())
    markers = dict(zip(bases, "osD^v<>ph*", strict=False))
    styles = dict(zip(bases, ["-", "--", "-.", ":"] * 3, strict=False))
    fig, axes = F._grid(3, 3, 3.6)
    metrics = (("wall_time", "wall time (s)"), ("iterations", "iterations"),
               ("time_per_iteration", "time per iteration (s)"))
    slopes = []
    handles: list[Line2D] = []
    for (base, form, cfg), g in groups:
        g = g.sort_values("N")
        label = f"{cfg} — {_short_problem(base)}" + (f" [{form}]" if multi_form else "")
        color = ctx.colors.get(cfg, "#555555")
        s = []
        for ax, (col, _) in zip(axes, metrics, strict=True):
            ns, vs = g["N"].to_numpy(float), g[col].to_numpy(float)
            ax.plot(ns, vs, ls=styles.get(base, "-"), color=color, lw=1.4)
            full = g["from_solved"].to_numpy(bool)
            ax.plot(ns[full], vs[full], markers.get(base, "o"), color=color, ms=5)
            ax.plot(ns[~full], vs[~full], markers.get(base, "o"), color=color, ms=5,
                    mfc="white")
            s.append(_fit_slope(ns, vs))
        slopes.append((_short_problem(base), form, cfg,
                       ", ".join(f"{int(n)}" for n in g["N"]), *s,
                       f"{int(g['solved'].sum())}/{int(g['runs'].sum())}"))
        handles.append(Line2D([], [], color=color, ls=styles.get(base, "-"),
                              marker=markers.get(base, "o"), label=F._short(label, 60)))
    all_n = sorted({int(n) for n in tab["N"]})
    for ax, (_, lab) in zip(axes, metrics, strict=True):
        F._log(ax)
        F._log(ax, "x")
        # ticks at the N values run, plainly labelled (a FixedLocator, not a NullLocator,
        # so figures.save_figure does not add minor log labels on a short axis)
        ax.xaxis.set_major_locator(FixedLocator(all_n))
        ax.xaxis.set_major_formatter(FixedFormatter([str(n) for n in all_n]))
        ax.xaxis.set_minor_locator(FixedLocator([]))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("collocation intervals N", fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(lab, fontsize=9)
    fig.legend(handles=handles, loc="outside lower center", ncols=min(3, len(handles)),
               fontsize=7.5, frameon=False)
    slope_df = pd.DataFrame(slopes, columns=["problem", "formulation", "config", "N values",
                                             "slope wall time", "slope iterations",
                                             "slope time/iteration", "solved"])
    fits = "; ".join(f"{c} on {p}: time/iteration ∝ N^{_slope_text(s)}"
                     for p, _, c, _, _, _, s, _ in slopes[:8])
    more = f" (and {len(slopes) - 8} more in the table)" if len(slopes) > 8 else ""
    cap = (f"Cost against the number of collocation intervals N (log-log), one line per "
           f"solver config (colour) and problem (marker, line style): median wall time, "
           f"median iterations (for the augmented Lagrangian its inner iterations, each of "
           f"which solves a linear system) and median time per iteration over solved runs; "
           f"hollow markers: no run solved at that N (median over all its runs). Fitted "
           f"slopes of time per iteration (1: linear in N, the banded collocation Jacobian): "
           f"{fits}{more}.")
    n_runs = int(tab["runs"].sum())
    body = ctx.figure(fig, "scaling", cap, n_runs)
    disp = slope_df.copy()
    for c in ("slope wall time", "slope iterations", "slope time/iteration"):
        disp[c] = [_slope_text(v) for v in disp[c]]
    body += ctx.table(disp, "Least-squares slopes of log(metric) against log(N) per group "
                      "(medians at each N as in the figure).", csv_name="scaling-slopes",
                      csv_frame=slope_df)
    disp_t = tab.copy()
    disp_t["wall_time"] = [T.fmt_time(v) for v in tab["wall_time"]]
    disp_t["time_per_iteration"] = [T.fmt_time(v) for v in tab["time_per_iteration"]]
    disp_t["iterations"] = [T.fmt_count(v) for v in tab["iterations"]]
    disp_t["N"] = [f"{int(n)}" for n in tab["N"]]
    disp_t["problem"] = [_short_problem(p) for p in tab["problem"]]
    body += ctx.table(disp_t.drop(columns="from_solved"), "Medians per group and N.",
                      csv_name="scaling", csv_frame=tab)
    return body


def validation_table(df: pd.DataFrame, rtol: float = AGREE_RTOL) -> pd.DataFrame:
    """Per (problem, config): f of its verified runs and the max relative difference
    |f - f*| / max(|f*|, 1) from f*, the best f among all verified runs of the problem.

    The max(., 1) keeps a near-zero optimum from turning rounding into a disagreement.
    """
    rows = []
    for prob, gp in df.groupby("problem", sort=True):
        ver = gp[gp["verified"] & np.isfinite(gp["f"])]
        f_star = float(ver["f"].min()) if len(ver) else math.nan
        scale = max(abs(f_star), 1.0) if np.isfinite(f_star) else math.nan
        for cfg, g in gp.groupby("config", sort=True):
            v = g[g["verified"] & np.isfinite(g["f"])]
            if len(v) and np.isfinite(f_star):
                dev = (v["f"] - f_star).abs() / scale
                worst = v.loc[dev.idxmax()]
                rel = float(dev.max())
                agrees = "yes" if rel <= rtol else "no"
                f = float(worst["f"])
            else:
                rel, agrees, f = math.nan, "not verified", math.nan
            rows.append((prob, cfg, int(len(g)), int(len(v)), f, f_star, rel, agrees))
    return pd.DataFrame(rows, columns=["problem", "config", "runs", "verified", "f", "f_best",
                                       "max_rel_diff", "agrees"])


def section_validation(ctx: ReportContext) -> str | None:
    """Claim C7: on the smooth trajectory problems every solver reaches the same optimum."""
    r = ctx.runs
    df = r[r["problem_name"].isin(VALIDATION_PROBLEMS) & (r["disturbance"] == 0)]
    if df.empty:
        return None
    tab = validation_table(df)
    disp = tab.copy()
    disp["problem"] = [_short_problem(p) for p in tab["problem"]]
    disp["f"] = ["—" if not np.isfinite(v) else f"{v:.12g}" for v in tab["f"]]
    disp["f_best"] = ["—" if not np.isfinite(v) else f"{v:.12g}" for v in tab["f_best"]]
    disp["max_rel_diff"] = ["—" if not np.isfinite(v) else f"{v:.2e}"
                            for v in tab["max_rel_diff"]]
    disp = disp.rename(columns={"f": "f (farthest verified run)", "f_best": "f* (best verified)",
                                "max_rel_diff": "max |f − f*| / max(|f*|, 1)",
                                "agrees": f"agrees (≤ {AGREE_RTOL:g})"})
    summary = []
    for prob, g in tab.groupby("problem", sort=True):
        ok = g[g["agrees"] == "yes"]
        ver = g[g["agrees"] != "not verified"]
        worst = g["max_rel_diff"].max()
        summary.append(f"{_short_problem(prob)}: {len(ok)}/{len(g)} configs agree"
                       + (f" (max rel. diff {worst:.1e})" if np.isfinite(worst) else "")
                       + (f", {len(g) - len(ver)} without a verified run"
                          if len(ver) < len(g) else ""))
    starts = ", ".join(sorted(df["start"].unique()))
    body = ctx.note("Claim C7 (all solvers reach the same optimum to 1e-6 relative): "
                    + "; ".join(summary) + ".")
    body += ctx.table(disp, f"Objective per problem and solver config over verified runs "
                      f"(starts: {starts}; disturbance 0); f* is the best f among the "
                      f"problem's verified runs, the difference is relative to max(|f*|, 1).",
                      csv_name="validation", csv_frame=tab)
    fin = tab[np.isfinite(tab["max_rel_diff"])]
    if len(fin):
        body += ctx.figure(_validation_figure(fin, ctx.colors), "validation",
                           f"Maximum relative difference of the objective from the best "
                           f"verified f per problem and solver config (log scale, exact "
                           f"agreement drawn at 1e-16); dashed: the claim's tolerance "
                           f"{AGREE_RTOL:g}. Configs without a verified run are not drawn.",
                           int(fin["verified"].sum()))
    return body


def _validation_figure(tab: pd.DataFrame, colors: Mapping[str, str]) -> Figure:
    probs = sorted(tab["problem"].unique())
    cfgs = sorted(tab["config"].unique())
    fig = F.new_figure(F.WIDTH * 0.75, 3.4)
    ax = fig.subplots()
    width = 0.8 / max(1, len(cfgs))
    for j, cfg in enumerate(cfgs):
        sub = tab[tab["config"] == cfg].set_index("problem")
        xs = [i + (j - (len(cfgs) - 1) / 2) * width for i, p in enumerate(probs)
              if p in sub.index]
        ys = [max(float(sub.loc[p, "max_rel_diff"]), F.LOG_FLOOR) for p in probs
              if p in sub.index]
        ax.bar(xs, ys, width=width * 0.9, color=colors.get(cfg, "#555555"), label=cfg,
               bottom=F.LOG_FLOOR * 0.1)
    F._log(ax)
    ax.axhline(AGREE_RTOL, color="#d62728", ls="--", lw=1.0)
    ax.set_xticks(range(len(probs)), [F._short(_short_problem(p), 30) for p in probs],
                  fontsize=8)
    ax.set_ylabel("max relative difference of f", fontsize=8)
    ax.set_ylim(F.LOG_FLOOR * 0.1, 1.0)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncols=min(5, len(cfgs)), loc="upper left")
    return fig


register_section("trajectories", section_trajectories)
register_section("robots", section_robots, title="Robot postures (inverse geometry)",
                 order=245)
register_section("scaling", section_scaling, title="Scaling with the number of intervals N",
                 order=250)
register_section("validation", section_validation,
                 title="Validation: same optimum across solvers (claim C7)", order=255)

__all__ = ["AGREE_RTOL", "MAX_SETS", "contact_instants", "definition", "draw_posture",
           "posture_figure", "representative", "scaling_table", "section_robots",
           "section_scaling", "section_trajectories", "section_validation",
           "trajectory_figure", "validation_table"]
