"""The harness: isolation, storage, resume and the run_key contract, with real problems and
deliberately misbehaving solvers."""

from __future__ import annotations

import numpy as np
import pytest

from robobench.bench.executor import Job, run_isolated
from robobench.bench.runner import execute_plan, plan
from robobench.bench.spec import RunSpec
from robobench.bench.store import Store


def spec(solver: str, seed: int = 0, problem: str = "rosenbrock-box", timeout: float = 30.0,
         **kw) -> RunSpec:
    return RunSpec("test", problem, solver, {}, "product-eq", "random", seed, timeout=timeout,
                   **kw)


def test_run_key_is_deterministic_and_sensitive():
    a, b = spec("test-good", 1), spec("test-good", 1)
    assert a.key == b.key
    assert a.key != spec("test-good", 2).key
    assert a.key != RunSpec("test", "rosenbrock-box", "test-good", {"tol": 1e-6},
                            start="random", seed=1).key
    assert a.key == spec("test-good", 1, timeout=99).key  # the time limit is not identity


def test_good_run_is_verified_and_stored(tmp_path):
    store = Store(tmp_path)
    rows = execute_plan([spec("test-good", s) for s in range(3)], store)
    assert len(rows) == 3
    df = store.runs(heavy=True)
    assert len(df) == 3 and df["solved"].all()
    np.testing.assert_allclose(np.stack(df["x"].to_numpy()), [[0.5, 0.25]] * 3, atol=1e-5)
    assert (df["n_grad"] > 0).all() and (df["verify_time"] > 0).all()


FAULTS = {
    "test-segfault": ("error", "SIGSEGV"),
    "test-hang": ("time_limit", "wall-clock limit"),
    "test-raise": ("error", "ZeroDivisionError"),
    "test-exit": ("error", "code 3"),
    "test-memory": ("error", "MemoryError"),
}


def test_each_fault_costs_exactly_one_row_and_the_study_goes_on(tmp_path):
    store = Store(tmp_path)
    specs = [spec("test-good", 0)]
    for name in FAULTS:
        specs.append(spec(name, 0, timeout=3.0))
    specs += [spec("test-nan", 0), spec("test-liar", 0), spec("test-good", 1)]
    rows = execute_plan(specs, store, jobs=2, memory_mb=2048)
    assert len(rows) == len(specs)
    df = store.runs().set_index("solver")
    for name, (status, reason) in FAULTS.items():
        assert df.loc[name, "status"] == status, name
        assert reason in df.loc[name, "message"], (name, df.loc[name, "message"])
        assert not df.loc[name, "solved"]
    assert "last trace row: iteration=7" in df.loc["test-segfault", "message"]
    assert "last trace row: iteration=2" in df.loc["test-hang", "message"]
    assert not df.loc["test-nan", "verified"]
    assert not df.loc["test-liar", "verified"]  # claimed converged, fails our KKT check
    assert df.loc["test-liar", "status"] == "converged"
    good = df.loc["test-good"]
    assert len(good) == 2 and good["solved"].all()


def test_rerun_skips_stored_and_force_reruns(tmp_path):
    store = Store(tmp_path)
    specs = [spec("test-good", s) for s in range(2)] + [spec("test-raise", 0)]
    execute_plan(specs, store)
    p = plan(specs, store)
    assert not p.todo and len(p.skipped) == 3
    assert [s.solver for s in plan(specs, store, "failed").todo] == ["test-raise"]
    assert len(plan(specs, store, "all").todo) == 3
    execute_plan(plan(specs, store, "all").todo, store)
    assert len(store.runs()) == 3  # rerun replaces, never duplicates


def test_corrupted_fragment_is_reported_and_skipped(tmp_path):
    store = Store(tmp_path)
    execute_plan([spec("test-good", 0)], store)
    (store.runs_dir / "garbage.parquet").write_bytes(b"not parquet at all")
    df = store.runs()
    assert len(df) == 1
    assert store.problems and "garbage.parquet" in store.problems[0][0]


def test_isolated_results_equal_in_process_results(tmp_path):
    from robobench.bench.worker import execute

    s = spec("test-good", 4)
    inproc = execute(s)["row"]
    (iso,) = list(run_isolated([Job(s)]))
    for k in ("n_grad", "n_f", "iterations", "f", "status"):
        assert inproc[k] == iso["row"][k]


def test_warm_start_reads_the_reference_solution_from_the_store(tmp_path):
    store = Store(tmp_path)
    ref = RunSpec("t", "rosenbrock-box", "test-good", start="reference")
    warm = RunSpec("t", "rosenbrock-box", "test-good", start="warm", seed=0,
                   warm_from=ref.key, phase=1)
    rows = execute_plan([ref, warm], store)
    by_start = {r["start"]: r for r in rows}
    np.testing.assert_allclose(by_start["warm"]["x0"], by_start["reference"]["x"])
    assert by_start["warm"]["n_grad"] < by_start["reference"]["n_grad"]


@pytest.mark.parametrize("bad", ["no-such-problem", "rosenbrock-box:foo=1"])
def test_bad_problem_in_spec_is_bad_input(bad, tmp_path):
    from robobench.errors import BadInput

    with pytest.raises(BadInput):
        execute_plan([RunSpec("t", bad, "test-good")], Store(tmp_path))


def test_corrupted_fragment_of_a_planned_run_is_run_again(tmp_path):
    store = Store(tmp_path)
    s = spec("test-good", 0)
    execute_plan([s], store)
    (store.runs_dir / f"{s.key}.parquet").write_bytes(b"truncated")
    p = plan([s], store)
    assert [t.key for t in p.todo] == [s.key]
    assert store.problems and s.key in store.problems[0][0]


def test_relax_homotopy_totals_and_one_continuing_trace():
    from robobench.bench.worker import HOMOTOPY_EPS, execute

    s = RunSpec("t", "mpcc-toy", "ipopt", {}, "relax-homotopy", "reference")
    out = execute(s)
    row, trace = out["row"], out["trace"]
    assert row["solved"], row["verify_reason"]
    stages = [r["stage"] for r in trace]
    assert stages == sorted(stages) and set(stages) == set(range(len(HOMOTOPY_EPS)))
    for key in ("iteration", "n_grad", "time"):
        values = [r[key] for r in trace]
        assert all(b >= a for a, b in zip(values, values[1:], strict=False)), key
    assert len({r["iteration"] for r in trace}) == len(trace)  # no iteration number reused
    assert trace[-1]["n_grad"] <= row["n_grad"]  # the trace never exceeds the total count
