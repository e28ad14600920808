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
