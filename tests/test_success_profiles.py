"""The two success measures (solved, best) and profiles that never invent data: hand-computed
cases for a known best value, a study best, an unattained infimum, NaN gradient counts and
pairs that were never run (issue 10 items 3 and 4)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from test_report import row, trace

from robobench.bench.store import Store
from robobench.report import build_report
from robobench.report import profiles as P

INF = math.inf


def frame(*rows: dict[str, object]) -> pd.DataFrame:
    return P.normalize_runs(pd.DataFrame([row(**r) for r in rows]))


def test_best_against_a_known_value():
    """hs071: SLSQP's verified local solution f = 129.5 is solved but not best (f* 17.014)."""
    df = frame(dict(solver="slsqp", f=129.5, f_best=17.014017),
               dict(solver="ipopt", f=17.0140175, f_best=17.014017),
               dict(solver="al", f=17.02, f_best=17.014017))  # 6e-3 > 1e-4 * 17.01
    assert df["solved"].tolist() == [True, True, True]
    assert df["best"].tolist() == [False, True, False]
    assert set(df["f_ref_source"]) == {"known"}


def test_best_against_the_study_best_on_the_same_nlp():
    """No known value: the reference is the lowest solved f of the study on that problem,
    over every solver and start; an unsolved run with a lower f does not set it."""
    df = frame(dict(solver="A", seed=0, f=2.0), dict(solver="B", seed=1, f=1.0),
               dict(solver="C", seed=2, f=0.5, solved=False, verified=False),
               dict(solver="A", seed=3, f=1.00005), dict(solver="A", problem="other", f=5.0))
    assert df["f_ref"].tolist() == [1.0, 1.0, 1.0, 1.0, 5.0]
    assert df["best"].tolist() == [False, True, False, True, True]
    assert set(df["f_ref_source"]) == {"study"}


def test_unattained_infimum_is_judged_by_feasibility_and_closeness():
    """mpcc-dempe (tagged unattained-infimum): f -> 28.25 only as w -> infinity, so no run is
    a verified local solution that attains it; a feasible run close to it is best."""
    kw = dict(problem="mpcc-dempe", problem_name="mpcc-dempe", family="mpcc", f_best=28.25,
              verified=False, solved=False, inf_pr_scaled=0.0, mpcc_residual=0.0)
    df = frame({**kw, "seed": 0, "f": 28.2501}, {**kw, "seed": 1, "f": 28.4},
               {**kw, "seed": 2, "f": 28.2501, "mpcc_residual": 1e-3})
    assert df["best"].tolist() == [True, False, False]
    assert set(df["f_ref_source"]) == {"infimum"}


# ---------------------------------------------------------------------------- NaN counts
#   p1, p2, p3: A (counted traces), C (a CasADi plugin: trace n_grad NaN, total n_grad 30)
def nan_count_store(root: Path) -> Store:
    st = Store(root)
    for p in ("p1", "p2", "p3"):
        st.write_run(row(problem=p, solver="A", n_grad=10, f=1.0),
                     trace((11, 1, 1), (1.0, 0, 10)))
        st.write_run(row(problem=p, solver="C", n_grad=30, iterations=6, f=1.0),
                     [{"iteration": i, "f": f, "inf_pr": 0.0, "inf_du": 1e-3, "n_grad": None}
                      for i, f in enumerate((11.0, 1.0))])
    return st


def test_nan_gradient_counts_never_become_one(tmp_path: Path):
    """On main, C's NaN counts became 0, floored to 1: 'solves 100% within one gradient'."""
    st = nan_count_store(tmp_path / "res")
    runs, traces = P.normalize_runs(st.runs()), st.traces()
    t = P.data_profile_times(runs, traces)
    np.testing.assert_array_equal(t["A"].to_numpy(), [10, 10, 10])
    np.testing.assert_array_equal(t["C"].to_numpy(), [30, 30, 30])  # its total, no guess
    assert P.configs_with_counts(runs, traces) == ["A"]
    assert P.configs_with_counts(runs) == ["A", "C"]  # run totals are real counts
    it = P.data_profile_times(runs, traces, budget="iteration")
    np.testing.assert_array_equal(it["C"].to_numpy(), [1, 1, 1])  # 2nd trace row, iteration 1


def test_report_leaves_uncounted_configs_off_the_gradient_axis(tmp_path: Path):
    nan_count_store(tmp_path / "res")
    index = build_report(tmp_path / "res", tmp_path / "out", strict=True)
    figs = tmp_path / "out" / "figures"
    grad = pd.read_csv(figs / "study-s-data-n-grad.csv")
    assert set(grad["config"]) == {"A"}
    assert not ((grad["budget"] <= 1) & (grad["d"] > 0)).any()
    iters = pd.read_csv(figs / "study-s-data-iteration.csv")
    assert set(iters["config"]) == {"A", "C"}
    text = index.read_text()
    assert "carry no real gradient counts: C (drawn on the iteration axis instead)" in text


# ---------------------------------------------------------------------------- never-run pairs
def test_never_run_pairs_are_not_failures(tmp_path: Path):
    """B was run on p1 and p2 only: its profile ends at 1 on the instances both ran, not at
    2/3 (main counted the pair it never ran as a failure)."""
    st = Store(tmp_path / "res")
    for p, a, b in (("p1", 10, 20), ("p2", 40, 20), ("p3", 10, None)):
        st.write_run(row(problem=p, solver="A", n_grad=a), trace((5, 1, 1), (1, 0, a)))
        if b is not None:
            st.write_run(row(problem=p, solver="B", n_grad=b), trace((5, 1, 1), (1, 0, b)))
    runs = P.normalize_runs(st.runs())
    sub, left_out = P.common_instances(runs, ["A", "B"])
    assert left_out == 1 and set(sub["problem"]) == {"p1", "p2"}
    index = build_report(tmp_path / "res", tmp_path / "out", strict=True)
    prof = pd.read_csv(tmp_path / "out" / "figures" / "study-s-perf-n-grad.csv")
    final = prof[prof["tau"] == INF].set_index("config")["rho"]
    assert final.to_dict() == {"A": 1.0, "B": 1.0}
    b = prof[(prof["config"] == "B") & np.isfinite(prof["tau"])]
    assert b[["tau", "rho"]].values.tolist() == [[1.0, 0.5], [2.0, 1.0]]
    assert "1 instances run by only some configs are left out" in index.read_text()


def test_a_disturbed_cost_is_one_nlp_per_seed():
    """Warm starts: each seed draws another disturbance direction, so another NLP with its
    own optimum; the reference is not the lowest f over every seed."""
    df = frame(dict(start="warm", disturbance=0.1, seed=0, f=0.13),
               dict(start="warm", disturbance=0.1, seed=1, f=0.38, solver="B"),
               dict(start="warm", disturbance=0.1, seed=1, f=0.38005, solver="A"),
               dict(start="random", seed=2, f=0.5), dict(start="random", seed=3, f=0.4))
    assert df["f_ref"].tolist() == [0.13, 0.38, 0.38, 0.4, 0.4]
    assert df["best"].tolist() == [True, True, True, False, True]
