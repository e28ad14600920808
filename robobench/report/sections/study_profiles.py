"""A study's performance profiles (wall time, gradient evaluations) and its data profile.

The math is robobench.report.profiles; this module turns its matrices into figures, CSVs and
captions that state what every curve counts (docs/report.md).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from robobench.report import figures as F
from robobench.report import html as H
from robobench.report import profiles as P
from robobench.report.context import ReportContext


def _counts_label(t: pd.DataFrame) -> dict[str, str]:
    """'solved a/b' per config of a metric matrix (finite entries over instances)."""
    n = len(t)
    return {c: f"{int(np.isfinite(t[c]).sum())}/{n}" for c in t.columns}


def profile_block(ctx: ReportContext, df: pd.DataFrame, stem: str, what: str) -> str:
    """Performance profiles on wall time and n_grad, and the data profile on n_grad."""
    configs = [c for c in ctx.configs if c in set(df["config"])]
    parts = []
    n_pairs = len(P.dedupe(df))  # runs behind a profile: one per (instance, config)
    for metric, label in (("wall_time", "wall time"), ("n_grad", "gradient evaluations")):
        t = P.metric_matrix(df, metric, configs=configs)
        if t.empty:
            parts.append(H.nodata(f"No instances for a profile on {label}."))
            continue
        curves = P.performance_profile(t)
        ratios = P.performance_ratios(t).reset_index().melt(
            id_vars=list(P.INSTANCE_COLS), var_name="config", value_name="ratio")
        rel_c = ctx.csv(curves, f"{stem}-perf-{metric}", "figures")
        rel_r = ctx.csv(ratios, f"{stem}-perf-{metric}-ratios", "figures")
        missing = int(len(t) * len(t.columns) - n_pairs)
        fig = F.profile_figure(curves, "tau", "rho", "log2(τ)  (ratio to the best config)",
                               "fraction of instances ρ(τ)", ctx.colors, log2_x=True,
                               title=f"Performance profile: {label}",
                               counts=_counts_label(t))
        cap = (f"Dolan–Moré performance profile on {label} for {what}: {len(t)} instances "
               f"(problem, formulation, start, seed, disturbance) × {len(t.columns)} configs; "
               f"unsolved runs{f' and {missing} pairs never run' if missing > 0 else ''} "
               f"are at τ = ∞ (legend: solved/instances). Curve data: {rel_c}; ratios: {rel_r}.")
        parts.append(ctx.figure(fig, f"{stem}-perf-{metric}", cap, n_pairs))
    traces = ctx.traces(df["run_key"])
    t = P.data_profile_times(df, traces, tau=1e-3, configs=configs)
    if t.empty:
        parts.append(H.nodata("No instances for a data profile."))
    else:
        curves = P.data_profile(t)
        rel = ctx.csv(curves, f"{stem}-data-n_grad", "figures")
        rel_t = ctx.csv(t.reset_index().melt(id_vars=list(P.INSTANCE_COLS), var_name="config",
                                             value_name="n_grad_to_tau"),
                        f"{stem}-data-n_grad-budgets", "figures")
        with_trace = int((df["trace_rows"].fillna(0) > 0).sum())
        fig = F.profile_figure(curves, "budget", "d",
                               "budget k (gradient evaluations)",
                               "fraction of instances d(k)", ctx.colors, log2_x=False,
                               title="Data profile: gradient evaluations, τ = 1e-3",
                               counts=_counts_label(t))
        cap = (f"Moré–Wild data profile (τ = 1e-3) on gradient evaluations for {what}: "
               f"{len(t)} instances; an instance is solved within k when a solved run reaches "
               f"f ≤ f_L + τ(f(x0) − f_L) at a feasible trace row after ≤ k gradient "
               f"evaluations (definition in docs/report.md); {with_trace} of the runs have "
               f"traces. Curve data: {rel}; per-instance budgets: {rel_t}.")
        parts.append(ctx.figure(fig, f"{stem}-data-n_grad", cap, n_pairs))
    return "".join(parts)
