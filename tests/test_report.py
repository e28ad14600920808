"""The report: profile math on hand-computed examples, and whole reports from small stores.

Synthetic rows are written with Store.write_run (the report reads nothing else), so the profile
values can be checked against numbers worked out by hand; one test stores real solver runs
(skipped when the SLSQP adapter is unavailable).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from robobench.bench.store import Store, run_key
from robobench.errors import BadInput
from robobench.report import build as B
from robobench.report import build_report, register_section
from robobench.report import profiles as P
from robobench.report import registry as R
from robobench.report import tables as T

INF = math.inf


def row(**kw: object) -> dict[str, object]:
    """A stored run row with defaults for everything the report reads."""
    base: dict[str, object] = {
        "study": "s", "problem": "p1", "problem_name": "p1", "family": "classic",
        "robot": "", "formulation": "product-eq", "solver": "A", "solver_options": "{}",
        "start": "random", "seed": 0, "disturbance": 0.0, "warm_from": "",
        "status": "converged", "verified": True, "solved": True, "f": 1.0, "n_grad": 10,
        "wall_time": 0.01, "created": "2024-01-01T00:00:00", "n_comp": 0,
    }
    base.update(kw)
    base.setdefault("run_key", run_key({k: base[k] for k in (
        "study", "problem", "formulation", "solver", "solver_options", "start", "seed",
        "disturbance")}))
    return base


def trace(*rows: tuple[float, float, int]) -> list[dict[str, float]]:
    """Trace rows from (f, inf_pr, cumulative n_grad) triples."""
    return [{"iteration": i, "f": f, "inf_pr": pr, "inf_du": 0.1 / (i + 1), "n_grad": ng,
             "time": 0.001 * i} for i, (f, pr, ng) in enumerate(rows)]


# ---------------------------------------------------------------------------- hand example
#   instance  A                         B
#   p1        n_grad 10, t 0.10 s       n_grad 20, t 0.05 s
#   p2        n_grad 50, t 0.40 s       n_grad 25, t 0.20 s   (B finds a better minimum)
#   p3        unsolved                  n_grad 40, t 0.30 s
def hand_store(root: Path) -> Store:
    st = Store(root)
    st.write_run(row(problem="p1", solver="A", n_grad=10, wall_time=0.10, f=1.0),
                 trace((11, 1, 1), (1.005, 1e-3, 4), (1.005, 1e-8, 6), (1.0, 0, 10)))
    st.write_run(row(problem="p1", solver="B", n_grad=20, wall_time=0.05, f=1.0),
                 trace((11, 1, 1), (2.0, 1e-8, 5), (1.0, 1e-9, 20)))
    st.write_run(row(problem="p2", solver="A", n_grad=50, wall_time=0.40, f=2.0),
                 trace((11, 1, 1), (2.0, 0, 50)))
    st.write_run(row(problem="p2", solver="B", n_grad=25, wall_time=0.20, f=1.0))  # no trace
    st.write_run(row(problem="p3", solver="A", n_grad=999, wall_time=9.0, f=7.0,
                     status="max_iter", verified=False, solved=False),
                 trace((3, 1, 1), (0.5, 0, 999)))
    st.write_run(row(problem="p3", solver="B", n_grad=40, wall_time=0.30, f=3.0),
                 trace((3.0, 0.5, 1), (3.0, 1e-7, 8), (3.0, 0, 40)))
    return st


@pytest.fixture
def hand(tmp_path: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    st = hand_store(tmp_path / "res")
    return P.normalize_runs(st.runs()), st.traces()


def test_performance_profile_on_hand_example(hand):
    runs, _ = hand
    t = P.metric_matrix(runs, "n_grad")
    assert list(t.columns) == ["A", "B"]
    np.testing.assert_array_equal(t["A"].to_numpy(), [10, 50, INF])
    r = P.performance_ratios(t)
    np.testing.assert_array_equal(r["A"].to_numpy(), [1, 2, INF])
    np.testing.assert_array_equal(r["B"].to_numpy(), [2, 1, 1])
    prof = P.performance_profile(t)
    a = prof[prof.config == "A"]
    np.testing.assert_allclose(a["tau"], [1, 2, INF])
    np.testing.assert_allclose(a["rho"], [1 / 3, 2 / 3, 2 / 3])
    np.testing.assert_allclose(a["log2_tau"], [0, 1, INF])
    b = prof[prof.config == "B"]
    np.testing.assert_allclose(b["rho"], [2 / 3, 1, 1])
    assert P.profile_fraction(r, 1.5).to_dict() == pytest.approx({"A": 1 / 3, "B": 2 / 3})


def test_performance_profile_on_time(hand):
    runs, _ = hand
    r = P.performance_ratios(P.metric_matrix(runs, "wall_time"))
    np.testing.assert_allclose(r["A"].to_numpy(), [2, 2, INF])
    np.testing.assert_allclose(r["B"].to_numpy(), [1, 1, 1])


def test_data_profile_on_hand_example(hand):
    """p1: A passes at its 3rd row (the 2nd is infeasible), B at its last; p2: A stops at a
    worse minimum (inf), B has no trace and is judged on its final point; p3: f0 == f_L, so the
    threshold uses max(1, |f_L|) and B passes at its first feasible row."""
    runs, traces = hand
    t = P.data_profile_times(runs, traces, tau=1e-3, feas_tol=1e-6)
    np.testing.assert_array_equal(t["A"].to_numpy(), [6, INF, INF])
    np.testing.assert_array_equal(t["B"].to_numpy(), [20, 25, 8])
    d = P.data_profile(t)
    b = d[d.config == "B"]
    np.testing.assert_allclose(b["budget"], [8, 20, 25, INF])
    np.testing.assert_allclose(b["d"], [1 / 3, 2 / 3, 1, 1])
    a = d[d.config == "A"]
    np.testing.assert_allclose(a["d"], [1 / 3, 1 / 3])


def test_missing_pair_counts_as_unsolved(hand):
    runs, _ = hand
    runs = runs[~((runs.problem == "p1") & (runs.solver == "B"))]
    t = P.metric_matrix(runs, "n_grad")
    assert t.loc[t.index.get_level_values("problem") == "p1", "B"].item() == INF


def test_duplicates_keep_the_latest_run(hand):
    runs, _ = hand
    dup = runs[(runs.problem == "p1") & (runs.solver == "A")].copy()
    dup["run_key"] = "zzz"
    dup["created"] = "2025-01-01"
    dup["n_grad"] = 12.0
    t = P.metric_matrix(pd.concat([runs, dup]), "n_grad")
    assert t["A"].iloc[0] == 12


def test_shifted_geometric_mean():
    assert P.shifted_geomean([1, 2, 4], 0.0) == pytest.approx(2.0)
    assert P.shifted_geomean([1, 2, 4], 10.0) == pytest.approx(
        math.exp(np.mean(np.log([11, 12, 14]))) - 10)
    assert math.isnan(P.shifted_geomean([], 10.0))


def test_config_labels_show_only_varying_options():
    df = pd.DataFrame({"solver": ["al", "al", "ipopt", "ipopt"], "solver_options": [
        json.dumps({"inner": "tron", "max_iter": 50}), json.dumps({"inner": "lbfgsb",
                                                                    "max_iter": 50}),
        "{}", ""]})
    assert list(P.config_labels(df)) == ["al[inner=tron]", "al[inner=lbfgsb]", "ipopt",
                                         "ipopt"]


def test_tables_have_denominators(hand):
    runs, _ = hand
    wide = T.success_matrix(runs, "problem", "config")
    assert wide.set_index("problem").loc["p3"].to_dict() == {"A": "0/1 · 0", "B": "1/1 · 1"}
    # p2: A is solved at f = 2, a local solution but not the best (B reaches f = 1)
    assert wide.set_index("problem").loc["p2"].to_dict() == {"A": "1/1 · 0", "B": "1/1 · 1"}
    m = T.metrics_table(runs, ("config",))
    a = m.set_index("config").loc["A"]
    assert (a["solved"], a["total"]) == (2, 3)
    assert a["median_n_grad"] == 30
    assert a["sgm_n_grad"] == pytest.approx(math.sqrt(20 * 60) - 10)
    assert T.display_metrics(m, ("config",))["solved"].tolist() == ["2/3", "3/3"]
    assert T.display_metrics(m, ("config",))["best"].tolist() == ["1/3", "3/3"]


# ---------------------------------------------------------------------------- whole reports
def assert_self_contained(index: Path) -> str:
    text = index.read_text()
    assert not re.search(r"https?://", text), "external reference in index.html"
    assert "<script" not in text and "<link" not in text
    out = index.parent
    manifest = (out / "figures" / "MANIFEST.txt").read_text().split()
    figs = [m for m in manifest if m.startswith("figures/") and m.endswith(".png")]
    assert len(figs) == text.count("<img ")
    for m in manifest:
        assert (out / m).is_file(), m
    for png in figs:
        assert (out / png).with_suffix(".svg").is_file()
        assert f'href="{png}"' in text
    # every figure caption counts its runs
    assert text.count("<figcaption>") == text.count("Based on ")
    return text


def rich_store(root: Path) -> Store:
    """Two solvers and an AL with two inner solvers from random starts, warm starts with
    three strategies, an MPCC with two formulations, an environment and a broken fragment."""
    st = Store(root)
    rng = np.random.default_rng(0)
    for prob in ("arm-ig:robot=lwr4", "hs071"):
        for solver, opts in (("ipopt", {}), ("slsqp", {}), ("al", {"inner": "tron"}),
                             ("al", {"inner": "lbfgsb"})):
            for seed in range(4):
                ok = bool(rng.random() < 0.75)
                ng = int(rng.integers(5, 200))
                st.write_run(row(study="ig", problem=prob, problem_name=prob.split(":")[0],
                                 family="ig", solver=solver, solver_options=json.dumps(opts),
                                 seed=seed, solved=ok, verified=ok, n_grad=ng,
                                 wall_time=ng * 1e-3, f=1.0 if ok else 5.0),
                             trace((10, 1, 1), (2, 1e-3, ng // 2), (1.0, 1e-9, ng)))
    for warm in ("primal", "primal-dual", "lsq"):
        for d in (0.0, 0.01, 0.1, 1.0):
            for seed in range(2):
                st.write_run(row(study="warm", problem="arm-ig:robot=lwr4", family="ig",
                                 solver="al", solver_options=json.dumps({"warm": warm}),
                                 start="warm", disturbance=d, seed=seed,
                                 n_grad=int(10 + 100 * d), solved=bool(seed == 0 or d < 1)))
    for form in ("product-eq", "scholtes:1e-4"):
        for solver in ("ipopt", "al"):
            st.write_run(row(study="mpcc", problem="mpcc-toy", family="mpcc", n_comp=2,
                             formulation=form, solver=solver, solved=form != "product-eq",
                             mpcc_residual=1e-9, contact_mode="AB"))
    st.write_environment({"date": "2024-01-01", "git_commit": "abc123", "cpu": "test-cpu",
                          "blas": "openblas", "threads": "OMP_NUM_THREADS=1",
                          "packages": {"casadi": "3.8.2"}})
    (st.runs_dir / "broken.parquet").write_bytes(b"not parquet")
    return st


@pytest.fixture(scope="module")
def rich_report(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("rich")
    rich_store(root / "results")
    return build_report(root / "results", root / "reports", strict=True)


def test_full_report_is_self_contained_and_complete(rich_report: Path):
    assert rich_report.name == "index.html" and rich_report.parent.name == "reports"
    text = assert_self_contained(rich_report)
    for title in ("Study: ig", "Study: warm", "Study: mpcc", "Warm starts against disturbance",
                  "Inner solvers of the augmented Lagrangian", "Warm-start strategies",
                  "Complementarity (MPCC) formulations", "Trajectories", "Environment"):
        assert f">{title}</h" in text, title
    assert "broken.parquet" in text and 'class="warn"' in text
    assert "abc123" in text and "test-cpu" in text
    assert re.search(r">\d+/4<", text)  # solved/total cells with their denominators
    figs = rich_report.parent / "figures"
    for name in ("study-ig-grads", "study-ig-perf-wall-time", "study-ig-perf-n-grad",
                 "study-ig-data-n-grad", "study-ig-convergence", "warm-start-n-grad",
                 "inner-n-grad", "warm-strategy"):
        assert (figs / f"{name}.png").is_file() and (figs / f"{name}.svg").is_file(), name
    prof = pd.read_csv(figs / "study-ig-perf-n-grad.csv")
    assert set(prof.columns) == {"config", "tau", "log2_tau", "rho"}
    assert set(prof.config) == {"al[inner=lbfgsb]", "al[inner=tron]", "ipopt", "slsqp"}
    assert (figs / "study-ig-data-n-grad.csv").is_file()


def test_missing_or_empty_store_is_bad_input(tmp_path: Path):
    with pytest.raises(BadInput) as e:
        build_report(tmp_path / "nope", tmp_path / "out")
    assert "no results store" in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "empty" / "runs").mkdir(parents=True)
    with pytest.raises(BadInput) as e:
        build_report(tmp_path / "empty", tmp_path / "out")
    assert "holds no readable runs" in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "empty" / "runs" / "x.parquet").write_bytes(b"junk")
    with pytest.raises(BadInput) as e:
        build_report(tmp_path / "empty", tmp_path / "out")
    assert "1 unreadable fragment" in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "out" / "index.html").exists()


def test_one_solver_only(tmp_path: Path):
    st = Store(tmp_path / "res")
    for seed in range(3):
        st.write_run(row(seed=seed, n_grad=10 + seed), trace((5, 1, 1), (1, 0, 10 + seed)))
    index = build_report(tmp_path / "res", tmp_path / "out", strict=True)
    text = assert_self_contained(index)
    assert "3/3" in text
    assert "No runs in the store match this section" in text  # warm, inner, ... sections


def test_only_failed_runs_without_traces(tmp_path: Path):
    st = Store(tmp_path / "res")
    for solver in ("A", "B"):
        for seed in range(2):
            st.write_run(row(solver=solver, seed=seed, status="max_iter", solved=False,
                             verified=False, wall_time=float("nan")))
    index = build_report(tmp_path / "res", tmp_path / "out", strict=True)
    text = assert_self_contained(index)
    assert "0/2" in text
    assert "No stored traces" in text


def test_rebuild_removes_only_its_own_stale_files(tmp_path: Path):
    st = Store(tmp_path / "res")
    st.write_run(row(study="old"))
    out = tmp_path / "out"
    build_report(tmp_path / "res", out, strict=True)
    assert (out / "figures" / "study-old-grads.png").is_file()
    (out / "notes.txt").write_text("mine")
    st.delete(st.stored_keys())
    st.write_run(row(study="new"))
    build_report(tmp_path / "res", out, strict=True)
    assert not (out / "figures" / "study-old-grads.png").exists()
    assert (out / "figures" / "study-new-grads.png").is_file()
    assert (out / "notes.txt").read_text() == "mine"


def test_registered_sections_and_failures(tmp_path: Path, sections_snapshot):
    st = Store(tmp_path / "res")
    st.write_run(row())

    def trajectories(ctx: B.ReportContext) -> str:
        from robobench.report.figures import new_figure

        fig = new_figure(4, 3)
        fig.subplots().plot([0, 1], [0, 1])
        return ctx.figure(fig, "traj-test", "A test trajectory.", len(ctx.runs))

    def broken(ctx: B.ReportContext) -> str:
        raise RuntimeError("boom")

    register_section("trajectories", trajectories)
    register_section("broken", broken, title="Broken section")
    assert R.registered_sections().index("trajectories") < R.registered_sections().index(
        "environment")
    index = build_report(tmp_path / "res", tmp_path / "out")
    text = assert_self_contained(index)
    assert ">Trajectories</h2>" in text and "A test trajectory. Based on 1 run." in text
    assert "section &#x27;Broken section&#x27; failed: RuntimeError: boom" in text
    with pytest.raises(RuntimeError, match="boom"):
        build_report(tmp_path / "res", tmp_path / "out", strict=True)


def test_report_from_real_solver_runs(tmp_path: Path):
    """hs071 and rosenbrock-box solved by SLSQP (and IPOPT when available), run in-process."""
    from robobench.solvers import get_solver

    try:
        from robobench.bench.spec import RunSpec
        from robobench.bench.worker import execute
    except ImportError as exc:  # the runner is not there yet
        pytest.skip(f"runner unavailable: {exc}")
    solvers = [s for s in ("slsqp", "ipopt") if get_solver(s).available()[0]]
    if "slsqp" not in solvers:
        pytest.skip("SLSQP adapter unavailable")
    st = Store(tmp_path / "res")
    for prob in ("hs071", "rosenbrock-box"):
        for solver in solvers:
            for start, seed in (("reference", 0), ("random", 1), ("random", 2)):
                spec = RunSpec(study="real", problem=prob, solver=solver, start=start,
                               seed=seed)
                payload = execute(spec)
                st.write_run(payload["row"], payload["trace"])
    runs = st.runs()
    assert runs["solved"].sum() >= len(runs) // 2
    index = build_report(tmp_path / "res", tmp_path / "out", strict=True)
    text = assert_self_contained(index)
    assert "Study: real" in text
    assert (tmp_path / "out" / "figures" / "study-real-convergence.png").is_file()


def test_sections_find_their_problems_by_tag(tmp_path: Path):
    """A section's problems come from problem tags: a newly registered problem with the tag
    joins the section, with no list of names to edit; a badly spelled tag is refused."""
    from robobench.problems import registry as PR

    runs = P.normalize_runs(pd.DataFrame([row(problem=p, problem_name=p, run_key=p)
                                          for p in ("arm-reach", "hs071", "my-arm-motion")]))
    ctx = B.ReportContext(Store(tmp_path / "none"), runs, tmp_path / "out")
    assert set(ctx.tagged("trajectory")["problem_name"]) == {"arm-reach"}
    PR.register_problem("my-arm-motion", "traj", tags=("trajectory",))(lambda: None)
    try:
        assert set(ctx.tagged("trajectory")["problem_name"]) == {"arm-reach", "my-arm-motion"}
        assert "my-arm-motion" in PR.problems_with_tag("trajectory")
    finally:
        del PR._PROBLEMS["my-arm-motion"]
    with pytest.raises(ValueError, match="tag"):
        PR.register_problem("x", "traj", tags=("Trajectory",))
