"""Warm-start strategies compared (runs with a "warm" option, per solver)."""

from __future__ import annotations

from robobench.report import figures as F
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.registry import register_section


def section_warm_strategy(ctx: ReportContext) -> str | None:
    """Warm-start strategies compared (grouped by the 'warm' option, per solver)."""
    df = ctx.runs[ctx.runs["warm"] != ""].copy()
    if df.empty:
        return None
    multi = df["solver"].nunique() > 1
    df["strategy"] = (df["solver"] + ":" + df["warm"]) if multi else df["warm"]
    groups = sorted(df["strategy"].unique())
    colors = F.palette(groups)
    body = ""
    if (df["disturbance"] > 0).any():
        body += ctx.figure(F.metric_vs_disturbance(df, "strategy", colors), "warm-strategy",
                           "Warm-start strategies: median gradient evaluations over solved "
                           "runs against the disturbance d; hollow markers: some runs at that "
                           "d unsolved.", int((df["disturbance"] > 0).sum()))
    body += ctx.table(T.success_matrix(df, ["problem", "disturbance"], "strategy"),
                      "Runs per problem and disturbance, by warm-start strategy: solved/total · "
                      "best.",
                      csv_name="warm-strategy-success")
    m = T.metrics_table(df, ("problem", "strategy"))
    body += ctx.table(T.display_metrics(m, ("problem", "strategy")),
                      "Cost over solved runs by warm-start strategy.",
                      csv_name="warm-strategy-metrics", csv_frame=m)
    return body


register_section("warm-strategy", section_warm_strategy, title="Warm-start strategies",
                 order=220)
