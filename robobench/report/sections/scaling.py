"""Scaling: wall time, iterations and time per iteration against the number of collocation
intervals N (log-log), with fitted slopes, and the evaluation floor (the time in derivative
evaluations alone, store column eval_time, dotted) with its share of the solve. Runs of the
``scaling`` study, and of problems tagged ``scaling`` at several N in any study."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter

from robobench.report import figures as F
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.rebuild import n_of, short_problem, without_param
from robobench.report.registry import register_section
from robobench.report.sections.common import json_object


def _slope_text(s: float) -> str:
    """A slope to two decimals ('0.00', not '6.37e-16', for a flat line)."""
    return "—" if not np.isfinite(s) else f"{s + 0.0:.2f}".replace("-0.00", "0.00")


def _share_text(v: float) -> str:
    """An evaluation share as a percentage ('—' where not measured)."""
    return "—" if not np.isfinite(v) else f"{100 * v:.0f} %"


def _fit_slope(ns: np.ndarray, vals: np.ndarray) -> float:
    """Least-squares slope of log(value) against log(N) (NaN with fewer than two points)."""
    ok = np.isfinite(ns) & np.isfinite(vals) & (ns > 0) & (vals > 0)
    if np.unique(ns[ok]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(ns[ok]), np.log(vals[ok]), 1)[0])


def _kkt_newton_steps(text: object) -> float:
    """The AL's KKT Newton steps from a run's solver_specific JSON (0 where absent): each
    solves the KKT augmented system but is not an inner iteration, so an iteration count
    without them would understate the AL's linear solves."""
    value = (json_object(text) or {}).get("kkt_newton_steps", 0)
    return float(value) if isinstance(value, (int, float)) else 0.0


def linear_solve_iterations(df: pd.DataFrame) -> np.ndarray:
    """Iterations as the scaling section counts them: a solver's own iterations, and for
    solvers with inner iterations (the AL) its inner iterations plus its KKT Newton steps,
    the steps that each cost one factorization of a linear system. NaN where zero."""
    inner = pd.to_numeric(df["inner_iterations"], errors="coerce").fillna(0.0).to_numpy(float)
    kkt = np.array([_kkt_newton_steps(t) for t in df.get("solver_specific",
                                                         pd.Series("", index=df.index))])
    iters = np.where(inner > 0, inner + kkt, df["iterations"].to_numpy(float))
    return np.where(iters > 0, iters, np.nan)


def scaling_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (problem without N, formulation, config) and N: run counts and the medians of wall
    time, iterations (AL: inner iterations and KKT Newton steps, the ones that cost a linear
    solve; ``linear_solve_iterations``) and time per
    iteration over solved runs (over all runs where none is solved, flagged)."""
    rows = []
    for (base, form, cfg, n), g in df.groupby(["base", "formulation", "config", "N"]):
        ok = g[g["solved"]]
        use = ok if len(ok) else g
        ev = pd.to_numeric(use["eval_time"], errors="coerce") if "eval_time" in use \
            else pd.Series(np.nan, index=use.index)
        rows.append((base, form, cfg, n, int(len(ok)), int(len(g)), bool(len(ok)),
                     float(use["wall_time"].median()), float(use["iters"].median()),
                     float((use["wall_time"] / use["iters"]).median()),
                     float(ev.median()) if ev.notna().any() else math.nan,
                     float((ev / use["wall_time"]).median()) if ev.notna().any()
                     else math.nan))
    return pd.DataFrame(rows, columns=["problem", "formulation", "config", "N", "solved",
                                       "runs", "from_solved", "wall_time", "iterations",
                                       "time_per_iteration", "eval_time", "eval_share"])


def section_scaling(ctx: ReportContext) -> str | None:
    """Cost against the number of collocation intervals N, log-log, with fitted slopes."""
    r = ctx.runs
    tagged = set(ctx.tagged("scaling")["run_key"])
    df = r[((r["study"] == "scaling") | r["run_key"].isin(tagged))
           & (r["start"] != "warm")].copy()
    df["N"] = [n_of(p) for p in df["problem"]]
    df = df[np.isfinite(df["N"])]
    if df.empty:
        return None
    df["base"] = [without_param(p, "N") for p in df["problem"]]
    df["iters"] = linear_solve_iterations(df)
    counts = df.groupby(["base", "formulation", "config"])["N"].nunique()
    keep = counts[counts >= 2].index
    df = df.set_index(["base", "formulation", "config"]).loc[keep].reset_index()
    if df.empty:
        return None
    tab = scaling_table(df)
    groups = list(tab.groupby(["problem", "formulation", "config"], sort=True))
    multi_form = tab["formulation"].nunique() > 1
    bases = sorted(tab["problem"].unique())
    markers = dict(zip(bases, "osD^v<>ph*", strict=False))
    styles = dict(zip(bases, ["-", "--", "-.", ":"] * 3, strict=False))
    fig, axes = F._grid(3, 3, 3.6)
    metrics = (("wall_time", "wall time (s)"), ("iterations", "iterations"),
               ("time_per_iteration", "time per iteration (s)"))
    slopes = []
    handles: list[Line2D] = []
    for (base, form, cfg), g in groups:
        g = g.sort_values("N")
        label = f"{cfg} — {short_problem(base)}" + (f" [{form}]" if multi_form else "")
        color = ctx.colors.get(cfg, "#555555")
        s = []
        for ax, (col, _) in zip(axes, metrics, strict=True):
            ns, vs = g["N"].to_numpy(float), g[col].to_numpy(float)
            ax.plot(ns, vs, ls=styles.get(base, "-"), color=color, lw=1.4)
            full = g["from_solved"].to_numpy(bool)
            ax.plot(ns[full], vs[full], markers.get(base, "o"), color=color, ms=5)
            ax.plot(ns[~full], vs[~full], markers.get(base, "o"), color=color, ms=5,
                    mfc="white")
            s.append(_fit_slope(ns, vs))
        # the evaluation floor: the time the solver spent in derivative evaluations alone
        ev = g["eval_time"].to_numpy(float)
        has_ev = np.isfinite(ev) & (ev > 0)
        if has_ev.any():
            ns = g["N"].to_numpy(float)
            axes[0].plot(ns[has_ev], ev[has_ev], ls=":", color=color, lw=1.1)
            per = ev / g["iterations"].to_numpy(float)
            axes[2].plot(ns[has_ev], per[has_ev], ls=":", color=color, lw=1.1)
        s.append(_fit_slope(g["N"].to_numpy(float), ev))
        share = g["eval_share"].to_numpy(float)
        slopes.append((short_problem(base), form, cfg,
                       ", ".join(f"{int(n)}" for n in g["N"]), *s,
                       _share_text(share[-1]) if share.size else "—",
                       f"{int(g['solved'].sum())}/{int(g['runs'].sum())}"))
        handles.append(Line2D([], [], color=color, ls=styles.get(base, "-"),
                              marker=markers.get(base, "o"), label=F._short(label, 60)))
    all_n = sorted({int(n) for n in tab["N"]})
    for ax, (_, lab) in zip(axes, metrics, strict=True):
        F._log(ax)
        F._log(ax, "x")
        # ticks at the N values run, plainly labelled (a FixedLocator, not a NullLocator,
        # so figures.save_figure does not add minor log labels on a short axis)
        ax.xaxis.set_major_locator(FixedLocator(all_n))
        ax.xaxis.set_major_formatter(FixedFormatter([str(n) for n in all_n]))
        ax.xaxis.set_minor_locator(FixedLocator([]))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("collocation intervals N", fontsize=8)
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(lab, fontsize=9)
    if tab["eval_time"].notna().any():
        handles.append(Line2D([], [], color="#555555", ls=":",
                              label="evaluations alone (f, grad, g, jac, hess)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(3, len(handles)),
               fontsize=7.5, frameon=False)
    slope_df = pd.DataFrame(slopes, columns=["problem", "formulation", "config", "N values",
                                             "slope wall time", "slope iterations",
                                             "slope time/iteration", "slope evaluations",
                                             "evaluation share at largest N", "solved"])
    fits = "; ".join(f"{c} on {p}: time/iteration ∝ N^{_slope_text(s)}"
                     for p, _, c, _, _, _, s, _, _, _ in slopes[:8])
    more = f" (and {len(slopes) - 8} more in the table)" if len(slopes) > 8 else ""
    cap = (f"Cost against the number of collocation intervals N (log-log), one line per "
           f"solver config (colour) and problem (marker, line style): median wall time, "
           f"median iterations (for the augmented Lagrangian its inner iterations and KKT "
           f"Newton steps, each of which solves a linear system) and median time per "
           f"iteration over solved runs; "
           f"hollow markers: no run solved at that N (median over all its runs). Dotted: "
           f"the same solver's time in derivative evaluations alone (store column "
           f"eval_time; absent where a solver does not report it), the floor under its "
           f"total and per-iteration time. Fitted "
           f"slopes of time per iteration (1: linear in N, the banded collocation Jacobian): "
           f"{fits}{more}.")
    n_runs = int(tab["runs"].sum())
    body = ctx.figure(fig, "scaling", cap, n_runs)
    disp = slope_df.copy()
    for c in ("slope wall time", "slope iterations", "slope time/iteration",
              "slope evaluations"):
        disp[c] = [_slope_text(v) for v in disp[c]]
    body += ctx.table(disp, "Least-squares slopes of log(metric) against log(N) per group "
                      "(medians at each N as in the figure).", csv_name="scaling-slopes",
                      csv_frame=slope_df)
    disp_t = tab.copy()
    disp_t["wall_time"] = [T.fmt_time(v) for v in tab["wall_time"]]
    disp_t["time_per_iteration"] = [T.fmt_time(v) for v in tab["time_per_iteration"]]
    disp_t["iterations"] = [T.fmt_count(v) for v in tab["iterations"]]
    disp_t["eval_time"] = [T.fmt_time(v) if np.isfinite(v) else "—" for v in tab["eval_time"]]
    disp_t["eval_share"] = [_share_text(v) for v in tab["eval_share"]]
    disp_t["N"] = [f"{int(n)}" for n in tab["N"]]
    disp_t["problem"] = [short_problem(p) for p in tab["problem"]]
    body += ctx.table(disp_t.drop(columns="from_solved"), "Medians per group and N.",
                      csv_name="scaling", csv_frame=tab)
    return body


register_section("scaling", section_scaling, title="Scaling with the number of intervals N",
                 order=250)
