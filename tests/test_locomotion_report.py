"""The locomotion report section's pure parts (robobench/report/sections/locomotion.py)."""

from __future__ import annotations

import math

import pandas as pd

from robobench.report.sections import locomotion as L


def test_wilson_interval_hand_computed() -> None:
    # Wilson 95 %: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.95996
    lo, hi = L.wilson(5, 10)
    assert abs(lo - 0.2366) < 1e-4 and abs(hi - 0.7634) < 1e-4
    lo, hi = L.wilson(0, 10)
    assert lo == 0.0 and abs(hi - 0.2775) < 1e-4
    assert all(math.isnan(v) for v in L.wilson(0, 0))


def test_summary_counts_gaits_and_classes() -> None:
    runs = pd.DataFrame({
        "problem": ["p"] * 4, "config": ["al"] * 4, "formulation": ["product-eq"] * 4,
        "start": ["random"] * 4, "solved": [True, True, True, False],
        "gait": [True, True, False, False], "gait_class": ["trot", "walk", "none", ""],
        "wall_time": [10.0, 20.0, 30.0, 40.0], "iterations": [5, 6, 7, 8]})
    s = L.summary(runs).iloc[0]
    assert s["runs"] == 4 and s["solved"].startswith("3/4") and s["gait"].startswith("2/4")
    assert s["gaits"] == "trot (1), walk (1)"
