"""The driver: skip what is stored, compile once, run isolated, store each run as it ends.

Order of work: runs whose start is a stored solution (warm starts) go after the runs they
start from, and read that solution back from the store, never from memory, so a resumed or
distributed study behaves exactly like an uninterrupted one.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from robobench.bench.environment import capture
from robobench.bench.executor import DEFAULT_MEMORY_MB, Job, run_isolated
from robobench.bench.spec import RunSpec, transcription
from robobench.bench.store import Store
from robobench.problems import build_problem
from robobench.solvers import get_solver

RERUN_CHOICES = ("none", "failed", "timeouts", "all")


@dataclass
class RunPlan:
    todo: list[RunSpec] = field(default_factory=list)
    skipped: list[RunSpec] = field(default_factory=list)
    unavailable: list[tuple[RunSpec, str]] = field(default_factory=list)


def plan(specs: Iterable[RunSpec], store: Store, rerun: str = "none") -> RunPlan:
    """Decide what runs: stored runs are skipped unless ``rerun`` selects them."""
    specs = _dedupe(specs)
    stored = store.read_status(s.key for s in specs)
    status = {k: v[0] for k, v in stored.items()}
    verified = {k: v[1] for k, v in stored.items()}
    out = RunPlan()
    availability = {name: get_solver(name).available() for name in {s.solver for s in specs}}
    for s in specs:
        k = s.key
        if k in status:
            again = (rerun == "all"
                     or rerun == "failed" and (status[k] == "error" or not verified[k])
                     or rerun == "timeouts" and status[k] == "time_limit")
            if not again:
                out.skipped.append(s)
                continue
        ok, why = availability[s.solver]
        if not ok:
            out.unavailable.append((s, why))
        out.todo.append(s)
    return out


def _dedupe(specs: Iterable[RunSpec]) -> list[RunSpec]:
    seen: dict[str, RunSpec] = {}
    for s in specs:
        seen.setdefault(s.key, s)
    return list(seen.values())


def precompile(specs: Iterable[RunSpec]) -> None:
    """Build every (problem, formulation) once in the driver, so forked workers inherit it."""
    for prob, form in sorted({(s.problem, s.formulation) for s in specs}):
        build_problem(prob, transcription(form))


def execute_plan(todo: list[RunSpec], store: Store, jobs: int = 1,
                 memory_mb: int = DEFAULT_MEMORY_MB,
                 on_done: Callable[[dict[str, Any]], None] | None = None,
                 backend: str = "processes",
                 on_start: Callable[[Job], None] | None = None) -> list[dict[str, Any]]:
    """Run the specs phase by phase; every finished run is stored before the next is read.
    ``on_start(job)`` is called as each run's worker starts (local backends only)."""
    store.ensure_writable()
    solvers = sorted({s.solver for s in todo})
    env = capture({s: get_solver(s).versions() for s in solvers
                   if get_solver(s).available()[0]})
    env_id = store.write_environment(env)
    precompile(todo)
    rows: list[dict[str, Any]] = []
    for phase in sorted({s.phase for s in todo}):
        batch = [Job(s, _warm_data(store, s)) for s in todo if s.phase == phase]
        if backend.startswith("dask"):
            from robobench.bench.dask_backend import run_dask

            results = run_dask(batch, backend.partition(":")[2], memory_mb)
        else:
            results = run_isolated(batch, jobs, memory_mb, on_start=on_start)
        for payload in results:
            row = payload["row"]
            row["env_id"] = env_id
            row["git_commit"] = env["git_commit"]
            row["host"] = env["host"]
            t_w = time.perf_counter()
            store.write_run(row, payload.get("trace", []))
            row["harness_time"] = (row.get("harness_time") or 0.0) + time.perf_counter() - t_w
            rows.append(row)
            if on_done:
                on_done(row)
    return rows


def _warm_data(store: Store, spec: RunSpec) -> dict[str, Any] | None:
    if spec.start != "warm":
        return None
    return store.read_run(spec.warm_from)
