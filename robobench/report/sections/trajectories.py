"""Trajectories: the study's Figs 4.3/4.4/4.6/4.7 for the problems tagged ``trajectory``.

Per (problem, solver config) the representative run (selection.representative): end-effector
x, y, z and the contact normal forces against time, and a 3D stick figure of the arm at the
contact instants with the contact planes. At most :data:`MAX_SETS` figure sets; a table lists
every group with the run key of its representative so that ``robobench plot KEY`` draws any
of them.
"""

from __future__ import annotations

import pandas as pd

from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.rebuild import definition_or_none, n_of, run_summary, short_problem
from robobench.report.registry import register_section
from robobench.report.robotfigs import contact_instants, trajectory_figure
from robobench.report.selection import representative, round_robin

#: at most this many trajectory figure sets (each is a tall figure: the page stays readable)
MAX_SETS = 8


def _problem_rank() -> dict[str, int]:
    """Contact motions first, then in registration order."""
    from robobench.problems.registry import problem_tags, problems_with_tag

    names = problems_with_tag("trajectory")
    order = sorted(names, key=lambda n: ("contact" not in problem_tags(n), names.index(n)))
    return {n: i for i, n in enumerate(order)}


def section_trajectories(ctx: ReportContext) -> str | None:
    """Figs 4.3/4.4/4.6/4.7: one figure set per (problem, config), representatives only."""
    r = ctx.tagged("trajectory")
    # a disturbed cost is another problem: its f is not comparable with the others'
    df = r[r["disturbance"] == 0]
    if df.empty:
        return None
    df = ctx.with_x(df)
    rank = _problem_rank()
    groups = {k: g for k, g in df.groupby(["problem", "config"], sort=False)}
    order = sorted(groups, key=lambda k: (rank.get(groups[k]["problem_name"].iloc[0], len(rank)),
                                          n_of(k[0]), k[0], not groups[k]["solved"].any(),
                                          k[1]))
    shown = round_robin(order, MAX_SETS)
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
        d = definition_or_none(key[0])
        if d is None:
            parts.append(ctx.nodata(f"{key[0]}: the problem id no longer builds (renamed "
                                    f"problem or parameter), so its runs cannot be drawn."))
            continue
        title = f"{short_problem(key[0])} — {run_summary(rep)}"
        fig = trajectory_figure(rep, d, title)
        if len(g) == 1:
            pick = "the only run of this problem and config"
        else:
            pick = ("the solved run with the lowest f" if rep["solved"]
                    else "no run solved: the most feasible run")
            pick += (f" of the {len(g)} runs of this problem and config "
                     f"({int(g['solved'].sum())} solved)")
        cap = (f"{short_problem(key[0])}, {run_summary(rep)}; run {rep['run_key']} "
               f"({rep['start']} start, seed {rep['seed']}), {pick}. Left: end-effector "
               f"x, y, z against time (line: the cubic trajectory rebuilt from the stored x; "
               f"dots: collocation points; squares: grid points; dotted: contact planes"
               f"{'; star: target' if key[0].startswith(('arm-reach', 'arm-pick')) else ''})"
               f"{' and the contact normal forces at the points' if d.info.get('contacts') else ''}"
               f", prescribed contact times dashed. Right: the arm at "
               f"{', '.join(f'{t:.3g} s ({lab})' for t, lab in contact_instants(d))}, the "
               f"end-effector path and the contact planes.")
        parts.append(ctx.figure(fig, f"trajectory-{short_problem(key[0])}-{key[1]}", cap, 1))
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


register_section("trajectories", section_trajectories, title="Trajectories", order=240)
