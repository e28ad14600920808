"""The augmented Lagrangian's inner solvers compared (solver "al" runs with an "inner"
option)."""

from __future__ import annotations

from robobench.report import figures as F
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.registry import register_section
from robobench.report.sections.common import add_panels, starts_text


def section_inner(ctx: ReportContext) -> str | None:
    """The augmented Lagrangian's inner solvers compared (grouped by the 'inner' option)."""
    df = ctx.runs[(ctx.runs["solver"] == "al") & (ctx.runs["inner"] != "")]
    if df.empty:
        return None
    df = add_panels(df)
    inners = sorted(df["inner"].unique())
    colors = F.palette(inners)
    body = ctx.table(T.success_matrix(df, ["problem", "start"], "inner"),
                     "Runs of solver 'al' per problem and start, by inner solver: "
                     "solved/total · best.")
    cold = df[df["start"] != "warm"]
    if len(cold):
        body += ctx.figure(F.strip_box(cold, "n_grad", "inner", "panel", colors, inners),
                           "inner-n_grad",
                           f"Gradient evaluations of the augmented Lagrangian by inner solver "
                           f"(starts: {starts_text(cold)}); red crosses: unsolved runs "
                           f"({int((~cold['solved']).sum())}).", len(cold))
    warm = df[df["start"] == "warm"]
    if (warm["disturbance"] > 0).any():
        body += ctx.figure(F.metric_vs_disturbance(warm, "inner", colors), "inner-warm",
                           "Warm-started augmented Lagrangian by inner solver: median gradient "
                           "evaluations over solved runs against the disturbance d.",
                           int((warm["disturbance"] > 0).sum()))
    m = T.metrics_table(df, ("problem", "inner"))
    body += ctx.table(T.display_metrics(m, ("problem", "inner")),
                      "Cost over solved runs by inner solver.", csv_name="inner-metrics",
                      csv_frame=m)
    return body


register_section("inner", section_inner, title="Inner solvers of the augmented Lagrangian",
                 order=210)
