"""Locomotion (problems tagged ``locomotion``): does the solver find a gait, and which one.

Everything is judged from the stored solutions by :mod:`robobench.problems.gait` (the solver's
status enters only through ``solved``, the harness's own verdict). Per problem and solver
config: success and gait rates with Wilson 95 % intervals, median time and iterations, the gait
classes found; for the best gait of each (lowest objective; else the best solved run, else the
best unsolved point, labelled as such in the caption): a gait
diagram (stance per foot against time), base and feet trajectories, normal forces, and a
side-view stick-figure strip of HyQ at the stance changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from robobench.report import tables as T
from robobench.report.claims import wilson
from robobench.report.context import ReportContext
from robobench.report.registry import register_section
from robobench.report.sections.common import json_object

#: at most this many (problem, config) pairs get figures
MAX_FIGURE_PAIRS = 6
LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def rate_text(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} [{lo:.0%}, {hi:.0%}]" if n else "-"


def judged(ctx: ReportContext, df: pd.DataFrame) -> pd.DataFrame:
    """The runs with their gait metrics (columns gait, gait_class, footfall, lift_offs, slip,
    penetration, clearance_min, metrics): the stored ``problem_metrics`` where the row has
    them, else computed from the stored x (read for those rows only). ``gait`` is always
    re-judged with the row's own ``solved``, so a re-verified store stays consistent."""
    from robobench.problems import gait
    from robobench.problems.registry import problem_definition

    df = df.reset_index(drop=True)
    col = df["problem_metrics"] if "problem_metrics" in df else pd.Series([None] * len(df))
    stored = [json_object(v) for v in col]
    missing = df[[m is None for m in stored]]
    xs = (ctx.with_x(missing[["run_key"]]).set_index("run_key")["x"] if not missing.empty
          else pd.Series(dtype=object))
    rows: list[dict[str, Any]] = []
    for i, r in df.iterrows():
        m = stored[i]
        if m is None:
            x = xs.get(r["run_key"])
            ok = x is not None and len(x) > 0
            m = gait.metrics_from_solution(problem_definition(r["problem"]),
                                           np.asarray(x, float), bool(r["solved"])) if ok else {}
        rows.append({"gait": gait.is_gait(m, bool(r["solved"])),
                     "gait_class": m.get("gait_class", ""),
                     "footfall": m.get("footfall_order", ""),
                     "lift_offs": "/".join(map(str, m.get("lift_offs", []))),
                     "slip": m.get("slip", np.nan), "penetration": m.get("penetration", np.nan),
                     "clearance_min": min(m["clearance"]) if m.get("clearance") else np.nan,
                     "metrics": m})
    return pd.concat([df, pd.DataFrame(rows)], axis=1)


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (problem, config, formulation, start)."""
    out = []
    for (prob, cfg, form, start), g in runs.groupby(["problem", "config", "formulation",
                                                      "start"]):
        classes = g.loc[g["gait"], "gait_class"].value_counts()
        out.append({
            "problem": prob, "config": cfg, "formulation": form, "start": start,
            "runs": len(g), "solved": rate_text(int(g["solved"].sum()), len(g)),
            "gait": rate_text(int(g["gait"].sum()), len(g)),
            "median time": T.fmt_time(g["wall_time"].median()),
            "median iterations": T.fmt_count(g["iterations"].median()),
            "gaits": ", ".join(f"{k} ({v})" for k, v in classes.items()) or "-",
        })
    return pd.DataFrame(out)


def _best(g: pd.DataFrame) -> tuple[pd.Series | None, str]:
    """The run to draw and what it is: the best gait, else the best solved run, else (so that
    an unsolved study still shows what the solvers reached) the unsolved run with the lowest
    objective among those whose point has every foot stepping, else any with a point."""
    has_x = g["metrics"].map(bool)  # metrics exist exactly where the run left a finite point
    stepping = g["metrics"].map(lambda m: bool(m.get("steps_ok", False)))
    for mask, kind in ((g["gait"], "gait"), (g["solved"], "solved run (no gait)"),
                       (has_x & stepping, "run, NOT solved (feet step)"),
                       (has_x, "run, NOT solved")):
        sub = g[mask]
        if not sub.empty:
            return sub.sort_values("f").iloc[0], kind
    return None, ""


def _gait_diagram(ax: Any, m: dict[str, Any], t: np.ndarray) -> None:
    from robobench.problems.gait import LEGS, runs

    dt = np.diff(t).mean() if t.size > 1 else 1.0
    for i in range(len(LEGS)):
        for a, b in runs(np.asarray(m["stance"][i], bool)):
            ax.broken_barh([(t[a] - dt / 2, t[b] - t[a] + dt)], (i - 0.4, 0.8),
                           color=LEG_COLORS[i])
    ax.set_yticks(range(4), LEGS)
    ax.set_ylim(3.6, -0.6)
    ax.set_xlabel("t (s)")
    ax.set_title(f"stance: {m.get('gait_class', '')} ({m.get('footfall_order', '')})",
                 fontsize=9)


def run_figure(problem: str, x: np.ndarray, m: dict[str, Any]) -> Any:
    """Gait diagram, base and feet trajectories, normal forces, stick strip of one run."""
    import matplotlib.pyplot as plt

    from robobench.problems import gait
    from robobench.problems.registry import problem_definition
    from robobench.problems.robots import load_robot

    d = problem_definition(problem)
    fa = gait.feet_along(d, x)
    fig = plt.figure(figsize=(11, 7.5))
    grid = fig.add_gridspec(3, 2, height_ratios=[1, 1, 1.1])
    ax = fig.add_subplot(grid[0, 0])
    _gait_diagram(ax, m, fa["t"])
    ax = fig.add_subplot(grid[0, 1])
    td, q, feet = fa["dense"]["t"], fa["dense"]["q"], fa["dense"]["feet"]
    ax.plot(td, q[:, 0] - q[0, 0], "k", label="base x")
    ax.plot(td, q[:, 2], "k--", label="base z")
    for i, leg in enumerate(gait.LEGS):
        ax.plot(td, feet[:, i, 0] - feet[0, i, 0], color=LEG_COLORS[i], lw=0.8,
                label=f"{leg} x")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title("base and feet along x (from the start)", fontsize=9)
    ax = fig.add_subplot(grid[1, 0])
    for i, leg in enumerate(gait.LEGS):
        ax.plot(td, 100 * feet[:, i, 2], color=LEG_COLORS[i], label=leg)
    ax.axhline(100 * gait.GAIT_CLEARANCE, color="0.6", ls=":", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("foot height (cm)")
    ax.legend(fontsize=7, ncol=4)
    ax = fig.add_subplot(grid[1, 1])
    for i, leg in enumerate(gait.LEGS):
        ax.step(fa["t"], fa["force"][:, i, 2], where="mid", color=LEG_COLORS[i], label=leg)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("normal force (m g)")
    ax.legend(fontsize=7, ncol=4)
    ax = fig.add_subplot(grid[2, :])
    _stick_strip(ax, load_robot(d.info["robot"]), fa, m)
    fig.tight_layout()
    return fig


def _stick_strip(ax: Any, robot: Any, fa: dict[str, Any], m: dict[str, Any]) -> None:
    """HyQ side view (x, z) at the start, at every stance change and at T, shifted apart."""
    st = np.asarray(m["stance"], bool)
    change = np.where(np.any(st[:, 1:] != st[:, :-1], axis=0))[0] + 1
    idx = sorted({0, *change.tolist(), st.shape[1] - 1})[:10]
    jp = robot.joint_positions()
    segs = robot.stick_segments()
    t = fa["t"]
    td, q = fa["dense"]["t"], fa["dense"]["q"]
    for n, p in enumerate(idx):
        k = int(np.argmin(np.abs(td - t[p])))
        P = np.asarray(jp(q[k]))
        off = 1.1 * n - P[0, 1]
        for a, b in segs:
            ax.plot([P[0, a] + off, P[0, b] + off], [P[2, a], P[2, b]], "k-", lw=1)
        for i in range(4):
            fx = P[:, robot.model.njoints + i]
            ax.plot(fx[0] + off, fx[2], "o", ms=4,
                    color=LEG_COLORS[i] if st[i, p] else "white", mec=LEG_COLORS[i])
        ax.text(off + P[0, 1], -0.08, f"{t[p]:.2f} s", ha="center", fontsize=7)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("side view at the stance changes (filled foot: stance)", fontsize=9)


def section_locomotion(ctx: ReportContext) -> str | None:
    df = ctx.tagged("locomotion")
    if df.empty:
        return None
    runs = judged(ctx, df)
    body = ctx.note(
        "A run is a <b>gait</b> when it is solved and every foot lifts off at least once with "
        ">= 2 cm clearance, stance slip <= 5 mm and penetration <= 0.1 mm (judged from the "
        "stored solution by robobench.problems.gait). Rates with Wilson 95 % intervals.")
    body += ctx.table(summary(runs), "Success and gait rates per problem, solver config, "
                      "formulation and start kind; median wall time and iterations over all runs.",
                      csv_name="locomotion-summary")
    pairs = 0
    for (prob, cfg), g in runs.groupby(["problem", "config"]):
        best, kind = _best(g)
        if best is None or not best["metrics"] or pairs >= MAX_FIGURE_PAIRS:
            continue
        pairs += 1
        x = ctx.with_x(pd.DataFrame({"run_key": [best["run_key"]]}))["x"].iloc[0]
        fig = run_figure(prob, np.asarray(x, float), best["metrics"])
        body += ctx.figure(fig, f"locomotion-{prob}-{cfg}",
                           f"{prob}, {cfg}: the best {kind} (f = {best['f']:.4g}, start "
                           f"{best['start']}#{best['seed']}). Top: stance per foot against time "
                           "and base/feet travel; middle: foot heights (dotted: 2 cm) and normal "
                           "forces; bottom: side views at the stance changes.", len(g))
    return body


register_section("locomotion", section_locomotion, title="Locomotion: gaits found by the solver",
                 order=240)
