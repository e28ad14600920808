"""A study's performance profiles (wall time, gradient evaluations) and its data profiles.

The math is robobench.report.profiles; this module turns its matrices into figures, CSVs and
captions that state what every curve counts (docs/report.md): which success measure (``solved``
for the chapter-3 figures, ``best`` for the second gradient profile and the data profiles,
whose f_L is the ``best`` reference), on which instances (those every plotted config ran), and
which configs are left out of a gradient axis because their runs carry no real counts.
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


def _scope(n_inst: int, left_out: int, dropped: list[str], axis: str) -> str:
    """The caption's statement of what the curves are computed on."""
    text = f"computed on the {n_inst} instances every plotted config ran"
    if left_out:
        text += f" ({left_out} instances run by only some configs are left out: a pair never "
        text += "run is not a failure)"
    if dropped:
        text += (f"; not on this {axis} axis, because their runs carry no real gradient "
                 f"counts: {', '.join(dropped)} (drawn on the iteration axis instead)")
    return text


def _perf(ctx: ReportContext, df: pd.DataFrame, configs: list[str], stem: str, what: str,
          metric: str, label: str, success: str, dropped: list[str]) -> str:
    sub, left_out = P.common_instances(df, configs)
    t = P.metric_matrix(sub, metric, configs=configs, success=success)
    if t.empty or not configs:
        return H.nodata(f"No instances that every config ran for a profile on {label}.")
    curves = P.performance_profile(t)
    ratios = P.performance_ratios(t).reset_index().melt(
        id_vars=list(P.INSTANCE_COLS), var_name="config", value_name="ratio")
    name = f"{stem}-perf-{metric}" + ("" if success == "solved" else f"-{success}")
    rel_c = ctx.csv(curves, name, "figures")
    rel_r = ctx.csv(ratios, f"{name}-ratios", "figures")
    fig = F.profile_figure(curves, "tau", "rho", "log2(τ)  (ratio to the best config)",
                           "fraction of instances ρ(τ)", ctx.colors, log2_x=True,
                           title=f"Performance profile: {label}, success = {success}",
                           counts=_counts_label(t))
    cap = (f"Dolan–Moré performance profile on {label} for {what}, success measure "
           f"'{success}': {len(t)} instances (problem, formulation, start, seed, disturbance) "
           f"× {len(t.columns)} configs, {_scope(len(t), left_out, dropped, 'gradient')}; "
           f"runs that are not {success} are at τ = ∞ (legend: {success}/instances). Curve "
           f"data: {rel_c}; ratios: {rel_r}.")
    return ctx.figure(fig, name, cap, len(P.dedupe(sub)))


def _data(ctx: ReportContext, df: pd.DataFrame, traces: pd.DataFrame, configs: list[str],
          stem: str, what: str, budget: str, dropped: list[str]) -> str:
    axis = "gradient evaluations" if budget == "n_grad" else "iterations"
    sub, left_out = P.common_instances(df, configs)
    t = P.data_profile_times(sub, traces, tau=1e-3, configs=configs, budget=budget)
    if t.empty or not configs:
        return H.nodata(f"No instances that every config ran for a data profile on {axis}.")
    curves = P.data_profile(t)
    name = f"{stem}-data-{budget}"
    rel = ctx.csv(curves, name, "figures")
    rel_t = ctx.csv(t.reset_index().melt(id_vars=list(P.INSTANCE_COLS), var_name="config",
                                         value_name=f"{budget}_to_tau"),
                    f"{name}-budgets", "figures")
    with_trace = int((sub["trace_rows"].fillna(0) > 0).sum())
    fig = F.profile_figure(curves, "budget", "d", f"budget k ({axis})",
                           "fraction of instances d(k)", ctx.colors, log2_x=False,
                           title=f"Data profile: {axis}, τ = 1e-3", counts=_counts_label(t))
    cap = (f"Moré–Wild data profile (τ = 1e-3) on {axis} for {what}: {len(t)} instances, "
           f"{_scope(len(t), left_out, dropped if budget == 'n_grad' else [], 'gradient')}; "
           f"an instance is solved within k when a solved run reaches f ≤ f_L + τ(f(x0) − f_L) "
           f"at a feasible trace row after ≤ k {axis}, with f_L the 'best' measure's "
           f"reference (the best known value, else the study's best solved f; docs/report.md); "
           f"{with_trace} of the runs have traces. Curve data: {rel}; per-instance budgets: "
           f"{rel_t}.")
    return ctx.figure(fig, name, cap, len(P.dedupe(sub)))


def profile_block(ctx: ReportContext, df: pd.DataFrame, stem: str, what: str) -> str:
    """Performance profiles on wall time (solved) and n_grad (solved, best); data profiles on
    gradient evaluations (configs with real counts) and, when some config has none, on
    iterations (every config)."""
    configs = [c for c in ctx.configs if c in set(df["config"])]
    traces = ctx.traces(df["run_key"])
    graded = P.configs_with_counts(df, None, configs)
    traced = P.configs_with_counts(df, traces, configs)
    parts = [_perf(ctx, df, configs, stem, what, "wall_time", "wall time", "solved", [])]
    dropped = [c for c in configs if c not in graded]
    parts.append(_perf(ctx, df, graded, stem, what, "n_grad", "gradient evaluations",
                       "solved", dropped))
    if (df["best"] == df["solved"]).all():
        parts.append(H.paragraph("The performance profile on gradient evaluations with success "
                                 "= best is the one above: every solved run of this study is "
                                 "best (within tolerance of the best known f)."))
    else:
        parts.append(_perf(ctx, df, graded, stem, what, "n_grad", "gradient evaluations",
                           "best", dropped))
    parts.append(_data(ctx, df, traces, traced, stem, what, "n_grad",
                       [c for c in configs if c not in traced]))
    if len(traced) < len(configs):
        parts.append(_data(ctx, df, traces, configs, stem, what, "iteration", []))
    return "".join(parts)
