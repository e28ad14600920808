"""Claim verdicts follow their stated rules (synthetic rows; the real ones come from suites)."""

import pandas as pd

from robobench.report.claims import c1, c6, c7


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
    return pd.DataFrame(base)


def test_c1_reproduced_only_when_ipopt_is_best_everywhere():
    df = rows(problem_name=["arm-ig"] * 4 + ["quadruped-ig"] * 4,
              solver=["ipopt", "ipopt", "al", "al"] * 2,
              solved=[True, True, True, False, True, True, True, True],
              n_grad=[20, 22, 30, 31, 15, 15, 10, 10])
    v = c1(df)
    assert v.verdict == "mixed"  # best on arm-ig (success), not on quadruped-ig (n_grad)
    df.loc[df.solver == "al", "n_grad"] = 99
    assert c1(df).verdict == "reproduced"
    assert c1(df.iloc[0:0]).verdict == "no data"


def test_c6_compares_product_eq_success_per_group():
    df = rows(problem_name=["mpcc-bard1", "mpcc-bard1", "quadruped-ig-mpcc",
                            "quadruped-ig-mpcc"],
              solver=["al", "ipopt", "al", "ipopt"], solved=[True, False, False, True],
              n_grad=[1, 1, 1, 1], n_comp=[1, 1, 4, 4], robot=["", "", "hyq", "hyq"])
    assert c6(df).verdict == "mixed"


def test_c7_needs_every_run_verified_and_agreeing():
    df = rows(problem=["block-1d:N=5"] * 2, problem_name=["block-1d"] * 2,
              solver=["al", "ipopt"], solved=[True, True], n_grad=[1, 1], f=[12.0, 12.0])
    assert c7(df).verdict == "reproduced"
    df.loc[1, "f"] = 12.1
    assert c7(df).verdict == "refuted"
