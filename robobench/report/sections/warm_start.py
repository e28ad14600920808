"""Warm starts against disturbance: median cost of warm-started runs against d."""

from __future__ import annotations

from robobench.report import figures as F
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.registry import register_section


def section_warm_start(ctx: ReportContext) -> str | None:
    """Median gradient evaluations per config against the disturbance of warm-started runs."""
    df = ctx.runs[ctx.runs["start"] == "warm"]
    if df.empty:
        return None
    fig = F.metric_vs_disturbance(df, "config", ctx.colors)
    body = ctx.figure(fig, "warm-start-n_grad",
                      "Warm starts: median gradient evaluations over solved runs against the "
                      "disturbance d of the cost (log axes), per solver config (solver + "
                      "options); hollow markers: some runs at that d unsolved.",
                      int((df["disturbance"] > 0).sum()))
    m = T.metrics_table(df, ("problem", "config", "disturbance"))
    body += ctx.table(T.display_metrics(m, ("problem", "config", "disturbance")),
                      "Warm-started runs per problem, config and disturbance.",
                      csv_name="warm-start-metrics", csv_frame=m)
    return body


register_section("warm-start", section_warm_start,
                 title="Warm starts against disturbance", order=200)
