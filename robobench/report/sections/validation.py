"""Validation (claim C7): on the problems tagged ``same-optimum`` every solver reaches the
same optimum, to ``claims.AGREE_RTOL`` relative. The numbers and the verdict are claims.py's
(one implementation of C7); this section draws them."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from robobench.report import figures as F
from robobench.report.claims import AGREE_RTOL, agreement_table, c7
from robobench.report.context import ReportContext
from robobench.report.rebuild import short_problem
from robobench.report.registry import register_section

#: the per-(problem, config) agreement table of claim C7 (claims.agreement_table)
validation_table = agreement_table


def section_validation(ctx: ReportContext) -> str | None:
    """Claim C7: on the smooth trajectory problems every solver reaches the same optimum."""
    r = ctx.tagged("same-optimum")
    df = r[r["disturbance"] == 0]
    if df.empty:
        return None
    tab = agreement_table(df)
    disp = tab.copy()
    disp["problem"] = [short_problem(p) for p in tab["problem"]]
    disp["f"] = ["—" if not np.isfinite(v) else f"{v:.12g}" for v in tab["f"]]
    disp["f_best"] = ["—" if not np.isfinite(v) else f"{v:.12g}" for v in tab["f_best"]]
    disp["max_rel_diff"] = ["—" if not np.isfinite(v) else f"{v:.2e}"
                            for v in tab["max_rel_diff"]]
    disp = disp.rename(columns={"f": "f (farthest verified run)", "f_best": "f* (best verified)",
                                "max_rel_diff": "max |f − f*| / max(|f*|, 1)",
                                "agree": f"runs within {AGREE_RTOL:g}",
                                "agrees": f"all runs agree (≤ {AGREE_RTOL:g})"})
    starts = ", ".join(sorted(df["start"].unique()))
    summary = []
    for prob, g in tab.groupby("problem", sort=True):
        worst = g["max_rel_diff"].max()
        n_ver = int((g["agrees"] != "not verified").sum())
        summary.append(f"{short_problem(prob)}: {int((g['agrees'] == 'yes').sum())}/{len(g)} "
                       f"configs agree"
                       + (f" (max rel. diff {worst:.1e})" if np.isfinite(worst) else "")
                       + (f", {len(g) - n_ver} without a verified run" if n_ver < len(g)
                          else ""))
    v = c7(df)
    body = ctx.note(f"Claim C7, verdict {v.verdict} (rule: {v.rule}): " + "; ".join(summary)
                    + ".")
    body += ctx.table(disp, f"Objective per problem and solver config over verified runs "
                      f"(starts: {starts}; disturbance 0); f* is the best f among the "
                      f"problem's verified runs, the difference is relative to max(|f*|, 1).",
                      csv_name="validation", csv_frame=tab)
    fin = tab[np.isfinite(tab["max_rel_diff"])]
    if len(fin):
        body += ctx.figure(_validation_figure(fin, ctx.colors), "validation",
                           f"Maximum relative difference of the objective from the best "
                           f"verified f per problem and solver config (log scale, exact "
                           f"agreement drawn at 1e-16); dashed: the claim's tolerance "
                           f"{AGREE_RTOL:g}. Configs without a verified run are not drawn.",
                           int(fin["verified"].sum()))
    return body


def _validation_figure(tab: pd.DataFrame, colors: Mapping[str, str]) -> Figure:
    probs = sorted(tab["problem"].unique())
    cfgs = sorted(tab["config"].unique())
    fig = F.new_figure(F.WIDTH * 0.75, 3.4)
    ax = fig.subplots()
    width = 0.8 / max(1, len(cfgs))
    for j, cfg in enumerate(cfgs):
        sub = tab[tab["config"] == cfg].set_index("problem")
        xs = [i + (j - (len(cfgs) - 1) / 2) * width for i, p in enumerate(probs)
              if p in sub.index]
        ys = [max(float(sub.loc[p, "max_rel_diff"]), F.LOG_FLOOR) for p in probs
              if p in sub.index]
        ax.bar(xs, ys, width=width * 0.9, color=colors.get(cfg, "#555555"), label=cfg,
               bottom=F.LOG_FLOOR * 0.1)
    F._log(ax)
    ax.axhline(AGREE_RTOL, color="#d62728", ls="--", lw=1.0)
    ax.set_xticks(range(len(probs)), [F._short(short_problem(p), 30) for p in probs],
                  fontsize=8)
    ax.set_ylabel("max relative difference of f", fontsize=8)
    ax.set_ylim(F.LOG_FLOOR * 0.1, 1.0)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncols=min(5, len(cfgs)), loc="upper left")
    return fig


register_section("validation", section_validation,
                 title="Validation: same optimum across solvers (claim C7)", order=255)
