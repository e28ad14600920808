"""The study's claims C1-C7 with their verdicts (computed by robobench.report.claims)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from robobench.report.claims import LEVEL, MIN_RUNS, MIN_SOLVED, verdicts
from robobench.report.context import ReportContext
from robobench.report.registry import register_section


def section_claims(ctx: ReportContext) -> str | None:
    df = ctx.runs
    if df.empty:
        return None
    rows = []
    for v in verdicts(df):
        rows.append({"claim": v.claim, "verdict": v.verdict, "rule": v.rule,
                     "measured": v.evidence or "-", "reproduce with": v.command})
    table = pd.DataFrame(rows)
    n = int(np.sum([x != "no data" for x in table["verdict"]]))
    return (ctx.note(f"{n} of {len(table)} claims have data in this store. Verdicts are computed "
                     f"from the stored runs by the rule shown; every success is a verified "
                     f"local solution (solved). Intervals in brackets are {LEVEL:.0%}: Wilson "
                     f"for success rates, bootstrap (percentile) for medians. A comparison "
                     f"needs at least {MIN_RUNS} runs per config ({MIN_SOLVED} solved for a "
                     f"median), else it is insufficient data; overlapping intervals are a tie, "
                     f"and a tie does not reproduce a claim that one solver is better.")
            + ctx.table(table, "The study's claims against what was measured here.",
                        csv_name="claims"))


register_section("claims", section_claims, title="The study's claims, measured", order=150)
