"""Figures of stored robot solutions: trajectories (the study's Figs 4.3/4.4/4.6/4.7) and
inverse-geometry postures, rebuilt from a run's x and its problem's definition.

Used by the report's trajectory and posture sections and by ``robobench plot`` (runplot.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from robobench.nlp import ProblemDef
from robobench.report import figures as F
from robobench.report.draw3d import bounds, draw_stick, plane_patch, set_box, view_from
from robobench.report.rebuild import load_robot, solution

#: length of a force arrow per body weight (m): forces of quadruped-ig-mpcc are in units of m g
FORCE_ARROW = 0.5
#: a foot lower than this (m) is drawn as touching the ground
GROUND_TOL = 1e-4
_PLANE_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#17becf")
_AXES = ("x", "y", "z")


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
    robot = load_robot(d.info["robot"])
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
    ax3.view_init(elev=22, azim=view_from([c["normal"] for c in contacts]))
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
    robot = load_robot(robot_name)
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
