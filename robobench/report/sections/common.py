"""Small helpers shared by the built-in report sections."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pandas as pd

#: above this many problems a study's per-problem figures get one panel per problem *name*
MAX_PANELS = 16


def add_panels(df: pd.DataFrame) -> pd.DataFrame:
    """``panel``: the problem id, or name/robot when there are too many problems to draw."""
    df = df.copy()
    if df["problem"].nunique() > MAX_PANELS:
        robot = df["robot"].where(df["robot"] != "", "")
        df["panel"] = df["problem_name"] + np.where(robot != "", " (" + robot + ")", "")
    else:
        df["panel"] = df["problem"]
    return df


def starts_text(df: pd.DataFrame) -> str:
    """The start kinds of the runs, for captions ('random, reference')."""
    return ", ".join(sorted(df["start"].unique())) or "none"


def json_object(text: Any) -> dict[str, Any] | None:
    """A JSON-object store column (solver_specific, problem_metrics) parsed, or None where the
    row has none (null, empty, or not a JSON object)."""
    if not isinstance(text, str) or not text:
        return None
    try:
        obj = json.loads(text)
    except ValueError:
        return None
    return obj if isinstance(obj, dict) else None
