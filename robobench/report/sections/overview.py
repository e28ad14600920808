"""The overview: studies in the store, how runs ended per config, claimed-but-unsolved runs."""

from __future__ import annotations

import pandas as pd

from robobench.report import html as H
from robobench.report import tables as T
from robobench.report.context import ReportContext
from robobench.report.sections.common import starts_text


def section_overview(ctx: ReportContext) -> str:
    df = ctx.runs
    rows = []
    for study, g in df.groupby("study"):
        rows.append((study, len(g), g["problem"].nunique(), g["config"].nunique(),
                     T.fraction(g["solved"].sum(), len(g)), starts_text(g)))
    studies = pd.DataFrame(rows, columns=["study", "runs", "problems", "configs", "solved",
                                          "starts"])
    body = ctx.table(studies, "Studies in the store.")
    body += ctx.table(T.status_table(df, "config"),
                      "How runs ended, per solver config: the solver's own status, then "
                      "robobench's verdicts (verified by the KKT check; solved: verified and, "
                      "for MPCCs, complementarity and objective).", csv_name="status")
    claimed = df[df["status"].isin(T.CLAIMS) & ~df["solved"]]
    if len(claimed):
        body += H.paragraph(f"{len(claimed)} runs claimed success (converged/acceptable) but "
                            f"are not solved by robobench's check; they count as unsolved.")
    return body
