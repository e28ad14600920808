"""Success tables and summary statistics over a normalised runs frame (profiles.normalize_runs).

Every table states its denominator ("18/20"), because a median over the 2 runs a solver
solved means nothing without the 18 it did not. Statistics of cost (gradient evaluations,
time) are taken over solved runs only; a solver that fails fast must not look cheap. Functions
return numeric frames (exported as CSV) and ``display_*`` turns them into strings for HTML.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from robobench.report.profiles import SHIFTS, shifted_geomean

#: statuses by which a solver claims success; claimed-but-unsolved runs are counted apart
CLAIMS = ("converged", "acceptable")


def fraction(solved: int, total: int) -> str:
    """'s/t' with its denominator ('0/0' for an empty cell is never produced: see callers)."""
    return f"{int(solved)}/{int(total)}"


def success_matrix(runs: pd.DataFrame, index: str | Sequence[str] = "problem",
                   columns: str = "config") -> pd.DataFrame:
    """Wide table per (index, columns) cell: 'solved/total · best' (both success measures,
    report/success.py; 'solved/total' alone for a frame without ``best``); '—' where
    nothing was run."""
    idx = [index] if isinstance(index, str) else list(index)
    if runs.empty:
        return pd.DataFrame()
    grp = runs.groupby([*idx, columns], observed=True)
    g = grp["solved"].agg(["sum", "count"])
    if "best" in runs:
        b = grp["best"].sum()
        cells = pd.Series([f"{fraction(s, c)} · {int(k)}" for s, c, k in
                           zip(g["sum"], g["count"], b, strict=True)], index=g.index)
    else:
        cells = pd.Series([fraction(s, c) for s, c in zip(g["sum"], g["count"], strict=True)],
                          index=g.index)
    wide = cells.unstack(columns).fillna("—")
    wide.columns.name = None
    return wide.reset_index()


def metrics_table(runs: pd.DataFrame, by: Sequence[str] = ("problem", "config")) -> pd.DataFrame:
    """Per group: counts, the medians and shifted geometric means of cost over solved runs.

    Columns: solved, best (0 for a frame without it), total, claimed_unsolved (status claims
    success but the run is not solved),
    median_n_grad, median_time, min_time, max_time, sgm_time (shift 10 ms), sgm_n_grad
    (shift 10).
    """
    by = list(by)
    cols = [*by, "solved", "best", "total", "claimed_unsolved", "median_n_grad", "median_time",
            "min_time", "max_time", "sgm_time", "sgm_n_grad"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for key, g in runs.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        ok = g[g["solved"]]
        claimed = int((g["status"].isin(CLAIMS) & ~g["solved"]).sum())
        ng = ok["n_grad"].dropna().to_numpy(float)
        wt = ok["wall_time"].dropna().to_numpy(float)
        n_best = int(g["best"].sum()) if "best" in g else 0
        rows.append((*key, int(len(ok)), n_best, int(len(g)), claimed,
                     float(np.median(ng)) if ng.size else math.nan,
                     float(np.median(wt)) if wt.size else math.nan,
                     float(wt.min()) if wt.size else math.nan,
                     float(wt.max()) if wt.size else math.nan,
                     shifted_geomean(wt, SHIFTS["wall_time"]),
                     shifted_geomean(ng, SHIFTS["n_grad"])))
    return pd.DataFrame(rows, columns=cols)


def status_table(runs: pd.DataFrame, by: str = "config") -> pd.DataFrame:
    """Counts of each status per group, plus the solved and verified counts.

    Shows *how* runs failed (an infeasible verdict is not a time limit) and the difference
    between what solvers claim (status) and what robobench verified.
    """
    if runs.empty:
        return pd.DataFrame()
    counts = pd.crosstab(runs[by], runs["status"])
    counts.columns.name = None
    counts["verified"] = runs.groupby(by)["verified"].sum().astype(int)
    counts["solved"] = runs.groupby(by)["solved"].sum().astype(int)
    if "best" in runs:
        counts["best"] = runs.groupby(by)["best"].sum().astype(int)
    counts["total"] = runs.groupby(by).size()
    return counts.reset_index()


# ---------------------------------------------------------------------------- formatting
def fmt_time(t: float) -> str:
    """Seconds in a readable unit (µs, ms, s)."""
    if t is None or not np.isfinite(t):
        return "—"
    if t < 1e-3:
        return f"{t * 1e6:.0f} µs"
    if t < 1.0:
        return f"{t * 1e3:.3g} ms"
    return f"{t:.3g} s"


def fmt_count(v: float) -> str:
    if v is None or not np.isfinite(v):
        return "—"
    return f"{v:.0f}" if abs(v - round(v)) < 1e-9 or v >= 100 else f"{v:.1f}"


def fmt_num(v: float) -> str:
    if v is None or not np.isfinite(v):
        return "—"
    return f"{v:.3g}"


def display_metrics(table: pd.DataFrame, by: Sequence[str] = ("problem", "config")
                    ) -> pd.DataFrame:
    """The metrics table with strings: 'solved/total', 'median (min–max)' time, means."""
    by = list(by)
    if table.empty:
        return pd.DataFrame(columns=[*by, "solved"])
    out = table[by].copy()
    out["solved"] = [fraction(s, t) for s, t in zip(table["solved"], table["total"],
                                                    strict=True)]
    out["best"] = [fraction(s, t) for s, t in zip(table["best"], table["total"], strict=True)]
    out["claimed, unsolved"] = [str(c) if c else "" for c in table["claimed_unsolved"]]
    out["median n_grad"] = [fmt_count(v) for v in table["median_n_grad"]]
    out["median time (min–max)"] = [
        "—" if not np.isfinite(m) else f"{fmt_time(m)} ({fmt_time(lo)}–{fmt_time(hi)})"
        for m, lo, hi in zip(table["median_time"], table["min_time"], table["max_time"],
                             strict=True)]
    out["sgm time"] = [fmt_time(v) for v in table["sgm_time"]]
    out["sgm n_grad"] = [fmt_count(v) for v in table["sgm_n_grad"]]
    return out
