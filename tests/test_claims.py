"""Claim verdicts follow their stated rules: Wilson and bootstrap intervals, minimum samples,
ties that never reproduce "X is better", a solver not run (synthetic rows; the real ones come
from suites)."""

import numpy as np
import pandas as pd
import pytest

from robobench.report import claims as C
from robobench.report.claims import c1, c2, c6, c7


def rows(**cols):
    n = len(next(iter(cols.values())))
    base = {"start": ["random"] * n, "study": ["ch3-random"] * n, "disturbance": [0.0] * n,
            "formulation": ["product-eq"] * n, "n_comp": [0] * n, "wall_time": [0.01] * n,
            "warm": [""] * n, "inner": [""] * n, "robot": [""] * n,
            "family": [{"arm-ig": "ig", "quadruped-ig": "ig"}.get(p, "other")
                       for p in cols["problem_name"]]}
    base.update(cols)
    base.setdefault("config", base["solver"])
    base.setdefault("verified", base["solved"])
    base.setdefault("problem", base["problem_name"])
    return pd.DataFrame(base)


def group(problem: str, solver: str, n: int, k: int, cost: float, **kw) -> pd.DataFrame:
    """n runs of one solver on one problem, k of them solved, n_grad around ``cost``."""
    rng = np.random.default_rng(abs(hash((problem, solver))) % 2**32)
    return rows(problem_name=[problem] * n, solver=[solver] * n,
                solved=[i < k for i in range(n)],
                n_grad=list(cost * (1 + 0.05 * rng.standard_normal(n))), **kw)


def test_wilson_interval_by_hand():
    lo, hi = C.wilson(18, 20)  # p = 0.9, z = 1.96: (p + z²/2n ± z sqrt(...)) / (1 + z²/n)
    z = 1.959963984540054
    centre = (0.9 + z * z / 40) / (1 + z * z / 20)
    half = z * np.sqrt(0.9 * 0.1 / 20 + z * z / 1600) / (1 + z * z / 20)
    assert (lo, hi) == pytest.approx((centre - half, centre + half))


def test_median_interval_contains_the_median():
    med, lo, hi = C.median_ci(np.arange(1.0, 41.0))
    assert med == 20.5 and lo < med < hi and lo > 10 and hi < 31


def test_c1_reproduced_only_with_separated_intervals():
    df = pd.concat([group("arm-ig", "ipopt", 30, 29, 20), group("arm-ig", "al", 30, 10, 20)])
    v = c1(df)
    assert v.verdict == "reproduced", v.evidence
    assert "29/30 solved [" in v.evidence and "{" not in v.evidence  # prose, not a dict
    # same rates and overlapping costs: a tie, never "reproduced"
    tie = pd.concat([group("arm-ig", "ipopt", 30, 30, 20), group("arm-ig", "al", 30, 30, 20)])
    assert c1(tie).verdict == "tie"
    # al clearly cheaper at equal rates: refuted
    ref = pd.concat([group("arm-ig", "ipopt", 30, 30, 40), group("arm-ig", "al", 30, 30, 10)])
    assert c1(ref).verdict == "refuted"
    assert c1(df.iloc[0:0]).verdict == "no data"


def test_small_samples_and_missing_solvers_are_insufficient():
    small = pd.concat([group("arm-ig", "ipopt", 5, 5, 10), group("arm-ig", "al", 5, 0, 10)])
    assert c1(small).verdict == "insufficient data"  # 5 runs < MIN_RUNS per config
    only = group("arm-ig", "al", 30, 30, 10)
    assert c1(only).verdict == "insufficient data"  # IPOPT was not run
    w = group("arm-ig", "ipopt", 30, 30, 10, start=["warm"] * 30,
              study=["ch3-warmstart"] * 30)
    assert c2(w).verdict == "insufficient data"  # SLSQP was not run


def test_c6_needs_both_rivals_and_separated_rates():
    kw = lambda n: dict(n_comp=[1] * n, robot=[""] * n)  # noqa: E731
    df = pd.concat([group("mpcc-bard1", "al", 30, 29, 5, **kw(30)),
                    group("mpcc-bard1", "ipopt", 30, 12, 5, **kw(30))])
    v = c6(df)
    assert v.verdict == "insufficient data" and "not run: slsqp" in v.evidence
    df = pd.concat([df, group("mpcc-bard1", "slsqp", 30, 10, 5, **kw(30))])
    assert c6(df).verdict == "reproduced"
    df.loc[df.solver == "ipopt", "solved"] = [True] * 28 + [False] * 2
    assert c6(df).verdict == "tie"  # 29/30 vs 28/30: the intervals overlap


def test_c7_needs_every_run_verified_and_agreeing():
    df = rows(problem=["block-1d:N=5"] * 2, problem_name=["block-1d"] * 2,
              solver=["al", "ipopt"], solved=[True, True], n_grad=[1, 1], f=[12.0, 12.0])
    assert c7(df).verdict == "reproduced"
    df.loc[1, "f"] = 12.1
    v = c7(df)
    assert v.verdict == "refuted" and "1/2 runs" in v.evidence


def test_one_implementation_of_c7():
    """The validation section draws claims.agreement_table, not a copy with its own rule."""
    from robobench.report.sections import validation

    assert validation.agreement_table is C.agreement_table
    assert validation.AGREE_RTOL is C.AGREE_RTOL


def test_thesis_suite_holds_the_mpcc_study():
    """C6 needs the MPCC study; `robobench suite thesis` lacked it (C6 judged on 4 arm runs)."""
    from robobench.bench.suite import load_suite

    thesis = {s.key for s in load_suite("thesis").specs}
    assert {s.key for s in load_suite("mpcc-quick").specs} <= thesis
