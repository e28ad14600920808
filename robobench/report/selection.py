"""Which stored runs stand for a group in a figure: representatives, fair round robins."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from robobench.report.rebuild import solution


def representative(group: pd.DataFrame) -> pd.Series:
    """The run that stands for a group: the solved run with the lowest f, else the most
    feasible run (lowest inf_pr, then f) among those with a solution."""
    with_x = group[[solution(r) is not None for r in group.to_dict("records")]]
    pool = with_x if len(with_x) else group
    solved = pool[pool["solved"]]
    if len(solved):
        return solved.sort_values(["f", "run_key"], na_position="last").iloc[0]
    inf = pd.to_numeric(pool.get("inf_pr"), errors="coerce").fillna(np.inf)
    order = pool.assign(_inf=inf).sort_values(["_inf", "f", "run_key"], na_position="last")
    return order.drop(columns="_inf").iloc[0]


def round_robin(keys: Sequence[tuple[str, str]], limit: int) -> list[tuple[str, str]]:
    """(problem, config) pairs, at most ``limit``, taking every problem's first config before
    any problem's second, so that a store with many configs still shows every problem."""
    by_problem: dict[str, list[tuple[str, str]]] = {}
    for k in keys:
        by_problem.setdefault(k[0], []).append(k)
    out: list[tuple[str, str]] = []
    level = 0
    while len(out) < limit and any(level < len(v) for v in by_problem.values()):
        for v in by_problem.values():
            if level < len(v) and len(out) < limit:
                out.append(v[level])
        level += 1
    return out
