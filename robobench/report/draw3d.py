"""3D drawing helpers for robots: stick figures, contact planes, equal-unit boxes.

Shared by the trajectory and posture figures (robotfigs.py) and by ``robobench plot``. Every
function draws on an ``Axes3D`` it is given; none creates a figure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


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


def view_from(normals: Sequence[Sequence[float]]) -> float:
    """Azimuth looking at the contact planes from their free side (walls behind the arm)."""
    xy = np.sum([np.asarray(n, float)[:2] for n in normals], axis=0) if normals else None
    if xy is None or np.linalg.norm(xy) < 1e-9:
        return -60.0
    return math.degrees(math.atan2(xy[1], xy[0]))
