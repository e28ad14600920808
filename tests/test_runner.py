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


def test_each_run_is_stored_as_it_finishes(tmp_path):
    """A finished run is on disk before the next one starts (one worker): a study stopped
    midway keeps what it finished (the batch used to be stored only once all of it ended)."""
    store = Store(tmp_path)
    stored_at_start: list[int] = []
    execute_plan([spec("test-good", s) for s in range(3)], store,
                 on_start=lambda job: stored_at_start.append(len(store.runs())))
    assert stored_at_start == [0, 1, 2]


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


def test_relax_homotopy_out_of_time_returns_the_stage_it_solved():
    """When the budget runs out the last stage that ran stands: its result is verified on its
    own NLP and the message names its eps (it named, and verified on, the next stage's, which
    never ran: al on quadruped-walk stopped in the eps = 1e-4 stage and said 1e-05)."""
    from robobench.bench.worker import HOMOTOPY_EPS, _solve_homotopy
    from robobench.problems import build_problem
    from robobench.solvers import get_solver

    nlp = build_problem("mpcc-toy", "scholtes:1")
    res, stage = _solve_homotopy(get_solver("ipopt")(), nlp, nlp.x0, None, None,
                                 {"max_time": 1e-9})
    assert stage.eps_comp == HOMOTOPY_EPS[0]
    assert res.message.startswith(f"homotopy stage eps={HOMOTOPY_EPS[0]:g}:"), res.message
    assert {row["stage"] for row in res.trace} == {0}


# ---------------------------------------------------------------- limits and budgets (issue 10, 14)
META = ("family", "robot", "n", "m", "n_eq", "n_comp", "f_best")


def test_failed_and_timed_out_rows_carry_the_problem_metadata(tmp_path):
    store = Store(tmp_path)
    specs = [spec(name, 0, problem="mpcc-toy", timeout=3.0)
             for name in ("test-hang", "test-raise", "test-segfault")]
    execute_plan(specs, store, jobs=2)
    df = store.runs()
    assert set(df["status"]) == {"time_limit", "error"}
    for col in META:
        assert df[col].notna().all(), col
    assert (df["family"] == "mpcc").all() and (df["n_comp"] == 1).all()


def test_the_solver_gets_the_run_time_limit_and_keeps_its_point(tmp_path):
    """The runner hands its wall-clock limit (less the margin) to the solver's max_time: a
    solver that runs out of time returns its last iterate and counters, stored, not killed."""
    store = Store(tmp_path)
    (row,) = execute_plan([spec("test-patient", 0, timeout=3.0)], store)
    assert row["status"] == "time_limit" and "max_time" in row["message"]
    max_time = float(row["message"].split()[1])
    assert 1.5 < max_time <= 3.0 - 0.5  # limit - build - max(0.5 s, 10 %)
    stored = store.read_run(row["run_key"])
    assert stored["x"] is not None and stored["n_grad"] > 0 and stored["family"]


@pytest.fixture
def temporary_problem():
    """Register a test-only problem for one test, and remove it afterwards."""
    from robobench.problems import register_problem, registry

    names = []

    def register(name, builder):
        names.append(name)
        register_problem(name, "classic")(builder)

    yield register
    for name in names:
        registry._PROBLEMS.pop(name, None)


def test_the_wall_clock_limit_covers_problem_construction(tmp_path, temporary_problem):
    """A problem whose definition takes 30 s under a 1 s limit costs about 1 s, not 30: the
    run has no digest without its problem, so it is stored as a time_limit row under the
    ``undefined`` marker digest, not run, and skipped when planned again with the same limit."""
    import time

    from robobench.problems.classic import rosenbrock_box

    def slow():
        time.sleep(30)
        return rosenbrock_box()

    temporary_problem("test-slow-build", slow)
    s = spec("test-good", 0, problem="test-slow-build", timeout=1.0)
    t = time.perf_counter()
    p = plan([s], Store(tmp_path))
    assert time.perf_counter() - t < 25  # not the builder's 30 s
    assert not p.todo and [(x, st) for x, st, _ in p.unbuilt] == [(s, "time_limit")]
    assert "construction exceeded the wall-clock limit of 1 s" in p.unbuilt[0][2]
    rows = execute_plan(p.todo, Store(tmp_path), unbuilt=p.unbuilt)
    assert [(r["status"], r["family"], r["verified"]) for r in rows] == [
        ("time_limit", "classic", False)]
    stored = Store(tmp_path).read_run(s.key)
    assert stored is not None and "wall-clock limit of 1 s" in stored["error_reason"]
    again = plan([spec("test-good", 0, problem="test-slow-build", timeout=1.0)],
                 Store(tmp_path))
    assert not again.todo and not again.unbuilt and [x.key for x in again.skipped] == [s.key]
    t = time.perf_counter()
    direct = spec("test-good", 1, problem="test-slow-build", timeout=1.0)
    rows = execute_plan([direct], Store(tmp_path))  # a direct caller: stored, not stuck
    assert [r["status"] for r in rows] == ["time_limit"]
    assert time.perf_counter() - t < 25


def test_the_wall_clock_limit_interrupts_a_real_casadi_build():
    """The limit reaches into CasADi-heavy compilation (whose Python wrappers swallow
    exceptions with bare excepts: the alarm repeats until the timeout gets through); the
    failure keeps the problem's family for the rows."""
    from robobench.bench.construction import DEFINITION_SECONDS, build_one
    from robobench.problems.registry import problem_definition

    # (cartpole-swingup:N=400 compiles in 0.2 s since the mapped collocation, issue 12)
    problem = "arm-two-walls:N=1000"
    problem_definition(problem)  # the definition (plan's part) is done: time the compilation
    DEFINITION_SECONDS.pop(problem, None)
    b = build_one(problem, "product-eq", 0.5, 0)
    assert b.failure is not None and b.failure[0] == "time_limit", b
    assert "exceeded the wall-clock limit of 0.5 s" in b.failure[1]
    assert b.seconds < 5.0  # compiling it takes several seconds
    assert b.meta == {"family": "traj"}


def test_a_timeout_raised_in_a_finalizer_is_not_handed_to_the_unraisable_hook(monkeypatch):
    """A ConstructionTimeout raised inside a __del__ during a build goes to
    sys.unraisablehook; the repeating alarm raises it again where it propagates, so the limits
    drop it there (the next alarm interrupted pytest's hook once and failed a test), and hand
    every other unraisable exception on."""
    import sys
    import types

    from robobench.bench.construction import ConstructionTimeout, construction_limits

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    with construction_limits(60.0, 0):
        sys.unraisablehook(types.SimpleNamespace(exc_value=ConstructionTimeout("late")))
        other = types.SimpleNamespace(exc_value=ValueError("a finalizer's own"))
        sys.unraisablehook(other)
    assert seen == [other]
    assert sys.unraisablehook == seen.append  # restored


def test_a_timeout_that_surfaces_as_another_exception_is_still_a_time_limit(
        temporary_problem):
    """A wrapper that swallows the alarm's exception and raises its own (CasADi's bare
    excepts, traceback formatting interrupted by the repeated alarm) must not turn a build
    that ran out of time into a failed build."""
    import time

    from robobench.bench.construction import (
        ConstructionTimeout,
        build_one,
        construction_limits,
    )
    from robobench.problems.classic import rosenbrock_box

    def swallowing():
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 3.0:
            try:
                time.sleep(0.01)
            except BaseException as exc:  # noqa: BLE001 - what a bare except does
                raise RuntimeError("wrapper failed") from exc
        return rosenbrock_box()

    temporary_problem("test-swallowing-build", swallowing)
    b = build_one("test-swallowing-build", "product-eq", 0.2, 0)
    assert b.failure is not None and b.failure[0] == "time_limit", b
    assert "exceeded the wall-clock limit of 0.2 s" in b.failure[1]
    assert b.seconds < 2.0
    with pytest.raises(ConstructionTimeout, match="RuntimeError as it was interrupted"):
        with construction_limits(0.1, 0):
            swallowing()
    with pytest.raises(ValueError):  # without the alarm, an error stays an error
        with construction_limits(5.0, 0):
            raise ValueError("a broken builder")


def test_memory_cap_covers_problem_construction(tmp_path, temporary_problem):
    from pathlib import Path

    from robobench.problems.classic import rosenbrock_box

    def fat():
        hog = np.ones(400_000_000)  # 3.2 GB
        return rosenbrock_box() if hog[0] else None

    temporary_problem("test-fat-build", fat)
    vm_kb = next(int(line.split()[1]) for line in Path("/proc/self/status").read_text()
                 .splitlines() if line.startswith("VmSize:"))
    cap_mb = vm_kb // 1024 + 1024
    s = spec("test-good", 0, problem="test-fat-build")
    p = plan([s], Store(tmp_path), memory_mb=cap_mb)
    assert not p.todo and "memory cap" in p.unbuilt[0][2], p.unbuilt
    assert p.unbuilt[0][1] == "error"
    # and the driver's own limit is restored afterwards (2.4 GB over a 1 GB headroom; untouched)
    assert np.empty(300_000_000).size


def _slow_verify(*args, **kwargs):
    import time

    time.sleep(60)


def test_verification_runs_on_its_own_budget_and_never_costs_the_solve(monkeypatch):
    """A verification that does not finish is stored as such: the solve's point, status and
    counters are kept, `verified` is false and the reason says so."""
    import robobench.bench.worker as worker

    monkeypatch.setattr(worker, "verify", _slow_verify)  # inherited by the forked worker
    s = spec("test-good", 0, timeout=30.0)
    (payload,) = list(run_isolated([Job(s)], verify_timeout=1.0))
    row = payload["row"]
    assert row["status"] == "converged" and row["x"] is not None and row["n_grad"] > 0
    assert not row["verified"] and not row["solved"]
    assert "verification did not finish within 1 s" in row["verify_reason"]


def test_a_crashing_verification_keeps_the_solve(monkeypatch):
    import os

    import robobench.bench.worker as worker

    monkeypatch.setattr(worker, "verify", lambda *a, **k: os._exit(7))
    (payload,) = list(run_isolated([Job(spec("test-good", 0))]))
    row = payload["row"]
    assert row["status"] == "converged" and row["x"] is not None
    assert not row["verified"] and "verification failed" in row["verify_reason"]


def test_a_lying_solvers_claimed_optimum_is_not_verified(tmp_path):
    (row,) = execute_plan([spec("test-dual-liar", 0, problem="mpcc-toy")], Store(tmp_path))
    assert row["status"] == "converged"
    assert not row["verified"] and not row["solved"], row["verify_reason"]


def test_solved_means_verified_and_second_order_not_failing():
    from robobench.bench.worker import solved_flag
    from robobench.kkt import Verification

    def ver(ok, so):
        nan = float("nan")
        return Verification(ok, "", 0, 0, 0, 0, "returned", 0, 0, 0, 1.0, None, None, nan,
                            second_order=so)

    assert solved_flag(ver(True, "pass")) and solved_flag(ver(True, "degenerate"))
    assert solved_flag(ver(True, "skipped"))
    assert not solved_flag(ver(True, "fail")) and not solved_flag(ver(False, "pass"))
