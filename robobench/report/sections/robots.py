"""Robot postures: 3D pictures of inverse-geometry solutions (problems tagged ``posture``).

An arm with its tool target; a legged robot on the ground plane, feet marked, and for a
contact problem the normal forces the solver chose as arrows.
"""

from __future__ import annotations

import pandas as pd

from robobench.nlp import ProblemDef
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.rebuild import definition, definition_or_none, short_problem, solution
from robobench.report.registry import register_section
from robobench.report.robotfigs import FORCE_ARROW, posture_figure
from robobench.report.selection import round_robin

#: at most this many postures per arm posture problem (three per legged one: wider figures)
MAX_POSTURES = 4
_ROBOT_NAMES = {"hyq": "HyQ"}


def _posture_picks(df: pd.DataFrame, limit: int) -> list[pd.Series]:
    """Up to ``limit`` runs: solved ones first, spread over problem ids, then contact modes
    and configs (the interesting differences between postures)."""
    ok = df[df["solved"]]
    pool = ok if len(ok) else df
    pool = pool.sort_values(["problem", "contact_mode", "config", "f", "run_key"])
    firsts = pool.drop_duplicates(["problem", "contact_mode", "config"])
    chosen = {k for _, k in round_robin(list(zip(firsts["problem"], firsts["run_key"],
                                                  strict=True)), limit)}
    return [r for _, r in firsts.iterrows() if r["run_key"] in chosen]


def _posture_caption(d: ProblemDef) -> str:
    """What a posture figure of this problem shows, from its definition: an arm with its
    tool target, or a legged robot on the ground, with its contact forces when it has them."""
    feet = d.info.get("feet") or []
    if not feet:
        return ("the arm at the solution (solid) and at its reference posture (dashed), the "
                "target point of the tool frame as a red star")
    robot = _ROBOT_NAMES.get(d.robot, d.robot)
    target = str(d.info.get("target_foot", "")).replace("_foot", "").upper()
    star = f"the {target} foot's target as a red star" if target else "the target as a red star"
    if "f" not in (d.var_blocks or {}):
        return (f"{robot} at the solution (solid) and at its reference posture (dashed) on the "
                f"ground plane, {star}, feet filled on the ground and hollow in the air")
    names = " ".join(str(f).replace("_foot", "").upper() for f in feet)
    return (f"{robot} at the solution with the contacts the solver chose: feet filled on the "
            f"ground and hollow in the air, normal forces as orange arrows ({FORCE_ARROW} m per "
            f"body weight m g, labelled in m g), {star}, the reference posture dashed; the "
            f"contact mode labels the feet {names} (G: in the air, H: loaded, B: on the ground "
            f"carrying nothing)")


def section_robots(ctx: ReportContext) -> str | None:
    """3D postures of the solutions of problems tagged ``posture``, rebuilt from the stored x
    (arm-ig, HyQ with and without complementarity contacts)."""
    from robobench.problems.registry import problems_with_tag

    df = ctx.tagged("posture")
    if df.empty:
        return None
    df = ctx.with_x(df)
    df = df[[solution(r) is not None for r in df.to_dict("records")]]
    if df.empty:
        return None
    parts = []
    names = problems_with_tag("posture")
    for name in names + sorted(set(df["problem_name"]) - set(names)):
        sub = df[df["problem_name"] == name]
        if sub.empty:
            continue
        first = definition_or_none(str(sub["problem"].iloc[0]))
        legged = bool(first is not None and first.info.get("feet"))
        picks = _posture_picks(sub, 3 if legged else MAX_POSTURES)
        picks = [p for p in picks if definition_or_none(p["problem"]) is not None]
        if not picks:
            parts.append(ctx.nodata(f"{name}: no stored problem id builds any more."))
            continue
        defs = [definition(p["problem"]) for p in picks]
        titles = []
        for p in picks:
            mode = f", mode {p['contact_mode']}" if p["contact_mode"] else ""
            solved = "solved" if p["solved"] else "NOT solved"
            titles.append(f"{short_problem(p['problem'])}\n{p['config']} ({p['start']}), "
                          f"{solved}, f = {T.fmt_num(p['f'])}{mode}")
        fig = posture_figure([p.to_dict() for p in picks], defs, titles)
        n_ok = int(sub["solved"].sum())
        cap = (f"{name}: {_posture_caption(defs[0])}. {len(picks)} run"
               f"{'s' if len(picks) != 1 else ''} shown "
               f"({'solved runs' if n_ok else 'no run solved: unsolved runs'}, spread over "
               f"problem instances, contact modes and configs) of {len(sub)} stored with a "
               f"solution ({n_ok} solved). Postures are rebuilt from the stored x.")
        parts.append(ctx.figure(fig, f"robots-{name}", cap, len(picks)))
    return "".join(parts) or None


register_section("robots", section_robots, title="Robot postures (inverse geometry)",
                 order=245)
