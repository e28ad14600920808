"""The per-study block of the report: success and cost tables, gradient evaluations per
solver (the study's Figs 3.3/3.4), performance and data profiles, convergence curves."""

from __future__ import annotations

import pandas as pd

from robobench.report import figures as F
from robobench.report import html as H
from robobench.report import profiles as P
from robobench.report import tables as T
from robobench.report.context import ReportContext, slug
from robobench.report.sections.common import add_panels, starts_text
from robobench.report.sections.study_profiles import profile_block
from robobench.report.success import MEASURES


def study_sections(ctx: ReportContext, study: str, df: pd.DataFrame) -> list[H.PageSection]:
    """The per-study block: tables, Figs 3.3/3.4, profiles, convergence curves."""
    stem = f"study-{study}"
    anchor = slug(stem)
    df = add_panels(df)
    out = [H.PageSection(anchor, f"Study: {study}", H.paragraph(
        f"{len(df)} runs, {df['problem'].nunique()} problems, {df['config'].nunique()} solver "
        f"configs, starts: {starts_text(df)}. Two success measures: {MEASURES['solved']}; "
        f"{MEASURES['best']}."))]

    succ = T.success_matrix(df, "problem", "config")
    body = ctx.table(succ, "Per problem (rows) and solver config (columns): solved/total · "
                     "best (the solved runs whose f is within tolerance of the best known "
                     "value, or of the study's best where none is known).",
                     csv_name=f"{stem}-success")
    m = T.metrics_table(df, ("problem", "config"))
    body += ctx.table(T.display_metrics(m), "Cost over solved runs per problem and config: "
                      "median gradient evaluations, median wall time (min–max), shifted "
                      "geometric means (time shift 10 ms, n_grad shift 10). 'claimed, "
                      "unsolved': the solver reported success but the run is not solved.",
                      csv_name=f"{stem}-metrics", csv_frame=m)
    overall = T.metrics_table(df, ("config",))
    body += ctx.table(T.display_metrics(overall, ("config",)),
                      "Over all problems of the study (means over different solved subsets "
                      "are not comparable: see the profiles).")
    out.append(H.PageSection(f"{anchor}-tables", "Success and cost", body, 3))

    cold = df[df["start"] != "warm"]
    if cold.empty:
        body = H.nodata("No runs from cold (reference or random) starts in this study.")
    else:
        n_bad = int((~cold["solved"]).sum())
        fig = F.strip_box(cold, "n_grad", "config", "panel", ctx.colors,
                          [c for c in ctx.configs if c in set(cold["config"])])
        body = ctx.figure(fig, f"{stem}-grads",
                          f"Gradient evaluations per solver config, one panel per problem "
                          f"(starts: {starts_text(cold)}), log scale. Dots and boxes: the "
                          f"{len(cold) - n_bad} solved runs; red crosses above each panel: "
                          f"the {n_bad} unsolved runs, counted over each config.",
                          len(cold))
    out.append(H.PageSection(f"{anchor}-grads", "Gradient evaluations per solver", body, 3))

    out.append(H.PageSection(f"{anchor}-profiles", "Performance and data profiles",
                             profile_block(ctx, df, stem, f"study {study}"), 3))

    all_traces = ctx.traces(df["run_key"])
    counted = set(P.configs_with_counts(df, all_traces))
    uncounted = sorted(set(df["config"]) - counted)
    picks = F.pick_median_runs(df[df["config"].isin(counted)], ("panel", "config"))
    traces = ctx.traces(picks["run_key"]) if not picks.empty else ctx.traces([])
    fig = F.convergence_figure(picks, traces, ctx.colors, "panel")
    left = (f" Not drawn, because their traces carry no gradient counts (their infeasibility "
            f"per iteration is in `robobench plot RUN_KEY`): {', '.join(uncounted)}."
            if uncounted else "")
    if fig is None:
        body = H.nodata("No stored traces with gradient counts for this study's runs." + left)
    else:
        n_panels = picks["panel"].nunique()
        shown = min(n_panels, 8)
        body = ctx.figure(fig, f"{stem}-convergence",
                          f"Primal and dual infeasibility against cumulative gradient "
                          f"evaluations for the median run (by n_grad, among solved runs) of "
                          f"each config on {shown} of {n_panels} problems; dashed: the config "
                          f"solved no run there (median unsolved run shown). Infeasibilities "
                          f"as logged by each solver; zero is drawn at 1e-16.{left}",
                          int(len(picks[picks["panel"].isin(
                              sorted(picks["panel"].unique())[:8])])))
    out.append(H.PageSection(f"{anchor}-convergence", "Convergence curves", body, 3))
    return out
