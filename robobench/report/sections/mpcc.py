"""Complementarity problems: success per config and formulation, residuals and contact modes."""

from __future__ import annotations

import pandas as pd

from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.registry import register_section


def section_mpcc(ctx: ReportContext) -> str | None:
    """Success on complementarity problems per solver config and formulation."""
    r = ctx.runs
    df = r[(r["family"] == "mpcc") | (r["n_comp"].fillna(0) > 0)]
    if df.empty:
        return None
    body = ctx.table(T.success_matrix(df, "config", "formulation"),
                     "MPCC runs per solver config (rows) and complementarity formulation "
                     "(columns): solved/total · best. Solved: verified (first order, with the "
                     "MPCC residual ≤ 1e-6) and second order not failing; best: also within "
                     "tolerance of the best known objective (an unattained infimum: see the "
                     "overview).",
                     csv_name="mpcc-success")
    rows = []
    for (prob, cfg, form), g in df.groupby(["problem", "config", "formulation"]):
        modes = g.loc[g["contact_mode"] != "", "contact_mode"].value_counts()
        rows.append((prob, cfg, form, T.fraction(g["solved"].sum(), len(g)),
                     T.fraction(g["best"].sum(), len(g)),
                     T.fraction(g["verified"].sum(), len(g)),
                     T.fmt_num(g["mpcc_residual"].median()), T.fmt_num(g["obj_gap"].median()),
                     ", ".join(f"{k} ({v})" for k, v in modes.head(4).items())))
    detail = pd.DataFrame(rows, columns=["problem", "config", "formulation", "solved", "best",
                                         "verified", "median comp. residual",
                                         "median objective gap", "contact modes"])
    body += ctx.table(detail, "Per problem: solved, best and verified counts, median "
                      "complementarity residual and objective gap over all runs, most frequent "
                      "contact modes.",
                      csv_name="mpcc-detail")
    return body


register_section("mpcc", section_mpcc, title="Complementarity (MPCC) formulations", order=230)
