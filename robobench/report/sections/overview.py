"""The overview: studies in the store, how runs ended per config, claimed-but-unsolved runs."""

from __future__ import annotations

import pandas as pd

from robobench.report import html as H
from robobench.report import success as S
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.sections.common import starts_text


def section_overview(ctx: ReportContext) -> str:
    df = ctx.runs
    rows = []
    for study, g in df.groupby("study"):
        rows.append((study, len(g), g["problem"].nunique(), g["config"].nunique(),
                     T.fraction(g["solved"].sum(), len(g)), T.fraction(g["best"].sum(), len(g)),
                     starts_text(g)))
    studies = pd.DataFrame(rows, columns=["study", "runs", "problems", "configs", "solved",
                                          "best", "starts"])
    body = ctx.note(f"Two success measures throughout: {S.MEASURES['solved']}; "
                    f"{S.MEASURES['best']}. A solved run that is not best is a local solution "
                    f"worse than the best known one.")
    body += ctx.table(studies, "Studies in the store.")
    body += ctx.table(T.status_table(df, "config"),
                      "How runs ended, per solver config: the solver's own status, then "
                      "robobench's verdicts (verified: the first-order KKT check, with the "
                      "MPCC residual on problems with pairs; solved: verified and second order "
                      "not failing; best: solved and within tolerance of the best known f).",
                      csv_name="status")
    claimed = df[df["status"].isin(T.CLAIMS) & ~df["solved"]]
    if len(claimed):
        body += H.paragraph(f"{len(claimed)} runs claimed success (converged/acceptable) but "
                            f"are not solved by robobench's check; they count as unsolved.")
    inf = sorted(S.unattained_problems(df["problem_name"]))
    if inf:
        g = df[df["problem_name"].isin(inf)]
        body += H.paragraph(
            f"{', '.join(inf)}: the best known value is an unattained infimum (no feasible "
            f"point reaches it; the problem is tagged {S.UNATTAINED_TAG}). No run can be a "
            f"local solution that attains it, so such a run counts as best when it is primal "
            f"feasible (scaled infeasibility and complementarity residual ≤ {S.FEAS_TOL:g}) and "
            f"its f is within {S.BEST_RTOL:g} relative of the infimum, verified or not; here "
            f"{int(g['best'].sum())}/{len(g)} runs are best, {int(g['solved'].sum())} solved, "
            f"{int(g['status'].isin(T.CLAIMS).sum())} claimed convergence.")
    return body
