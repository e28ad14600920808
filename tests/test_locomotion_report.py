"""The locomotion report section's pure parts (robobench/report/sections/locomotion.py)."""

from __future__ import annotations

import pandas as pd

from robobench.report.sections import locomotion as L


def test_rate_text_carries_the_wilson_interval() -> None:
    # Wilson 95 % of 5/10: (0.2366, 0.7634), of 0/10: (0, 0.2775), computed by hand
    # (claims.wilson, the one implementation, is tested in test_claims.py)
    assert L.rate_text(5, 10) == "5/10 [24%, 76%]"
    assert L.rate_text(0, 10) == "0/10 [0%, 28%]"
    assert L.rate_text(0, 0) == "-"


def test_summary_counts_gaits_and_classes() -> None:
    runs = pd.DataFrame({
        "problem": ["p"] * 4, "config": ["al"] * 4, "formulation": ["product-eq"] * 4,
        "start": ["random"] * 4, "solved": [True, True, True, False],
        "gait": [True, True, False, False], "gait_class": ["trot", "walk", "none", ""],
        "wall_time": [10.0, 20.0, 30.0, 40.0], "iterations": [5, 6, 7, 8]})
    s = L.summary(runs).iloc[0]
    assert s["runs"] == 4 and s["solved"].startswith("3/4") and s["gait"].startswith("2/4")
    assert s["gaits"] == "trot (1), walk (1)"


class _NoX:
    """A report context whose store holds no x: judged() must not need one for rows that
    carry their stored metrics."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def with_x(self, df: pd.DataFrame) -> pd.DataFrame:
        self.asked += list(df["run_key"])
        return df.assign(x=[None] * len(df))


def test_judged_uses_the_stored_metrics_and_rejudges_gait_with_solved() -> None:
    import json

    m = {"gait_ok": True, "gait": True, "gait_class": "trot", "footfall_order": "RF-LF-LH-RH",
         "lift_offs": [1, 1, 1, 1], "slip": 0.001, "penetration": 0.0,
         "clearance": [0.05, 0.04, 0.03, 0.06]}
    df = pd.DataFrame({"run_key": ["a", "b", "c"], "problem": ["quadruped-walk:N=2"] * 3,
                       "solved": [True, False, True],
                       "problem_metrics": [json.dumps(m), json.dumps(m), None]})
    ctx = _NoX()
    j = L.judged(ctx, df).set_index("run_key")
    assert ctx.asked == ["c"]  # only the row without stored metrics looks for its x
    assert j.loc["a", "gait"] and j.loc["a", "gait_class"] == "trot"
    assert j.loc["a", "footfall"] == "RF-LF-LH-RH" and j.loc["a", "clearance_min"] == 0.03
    assert not j.loc["b", "gait"]  # stored gait_ok, but the row is not solved
    assert j.loc["c", "metrics"] == {} and not j.loc["c", "gait"]
