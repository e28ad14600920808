"""The driver: skip what is stored, compile once, run isolated, store each run as it ends.

Order of work: runs whose start is a stored solution (warm starts) go after the runs they
start from, and read that solution back from the store, never from memory, so a resumed or
distributed study behaves exactly like an uninterrupted one.

Problem construction is part of a run's limits: the driver builds each (problem, formulation)
once under the largest wall-clock limit of its runs and the memory cap (robobench/bench/
construction.py), and charges the build's duration to every run on it; a build over a run's
limit makes that run a ``time_limit`` row without forking a worker. Every row a run leaves,
failed or timed out ones included, carries the problem's metadata (family, robot, n, m, n_eq,
n_comp, f_best), so that every report filter sees it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from robobench.bench.construction import Built, build_all
from robobench.bench.environment import capture
from robobench.bench.executor import DEFAULT_MEMORY_MB, Job, failure_payload, run_isolated
from robobench.bench.spec import RunSpec
from robobench.bench.store import Store
from robobench.solvers import get_solver

RERUN_CHOICES = ("none", "failed", "timeouts", "all")


@dataclass
class RunPlan:
    todo: list[RunSpec] = field(default_factory=list)
    skipped: list[RunSpec] = field(default_factory=list)
    unavailable: list[tuple[RunSpec, str]] = field(default_factory=list)
    #: runs whose problem could not even be defined within their wall-clock limit: without
    #: its definition a run has no key, so they are neither run nor stored (the CLI says so)
    unbuilt: list[tuple[RunSpec, str]] = field(default_factory=list)


def _unbuildable(specs: list[RunSpec], memory_mb: int) -> dict[str, str]:
    """Problems whose definition (needed for the run keys) cannot be built within the largest
    wall-clock limit of their runs and the memory cap: {problem: why}."""
    from robobench.bench.construction import define_within_limit

    limits: dict[str, float] = {}
    for s in specs:
        limits[s.problem] = max(limits.get(s.problem, 0.0), s.timeout)
    return {p: why for p, lim in sorted(limits.items())
            if (why := define_within_limit(p, lim, memory_mb)) is not None}


def _definable(specs: list[RunSpec], memory_mb: int) -> list[RunSpec]:
    """The specs whose problems can be defined in time (plan() has already said which could
    not; a direct caller of execute_plan is told here, on stderr)."""
    failed = _unbuildable(specs, memory_mb)
    for prob, why in failed.items():
        print(f"warning: {prob}: {why}; its runs were not run", file=sys.stderr)
    return [s for s in specs if s.problem not in failed]


def plan(specs: Iterable[RunSpec], store: Store, rerun: str = "none",
         memory_mb: int = 0) -> RunPlan:
    """Decide what runs: stored runs are skipped unless ``rerun`` selects them; runs whose
    problem cannot be defined within their limits are set aside (``unbuilt``)."""
    specs = list(specs)
    failed = _unbuildable(specs, memory_mb)
    unbuilt = [(s, failed[s.problem]) for s in specs if s.problem in failed]
    specs = _dedupe(s for s in specs if s.problem not in failed)
    stored = store.read_status(s.key for s in specs)
    status = {k: v[0] for k, v in stored.items()}
    verified = {k: v[1] for k, v in stored.items()}
    out = RunPlan(unbuilt=unbuilt)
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


def precompile(specs: Iterable[RunSpec], memory_mb: int = 0
               ) -> dict[tuple[str, str], Built]:
    """Build every (problem, formulation) once in the driver, so forked workers inherit it;
    each build under the largest wall-clock limit of its runs and the memory cap."""
    specs = list(specs)
    limits: dict[tuple[str, str], float] = {}
    for s in specs:
        key = (s.problem, s.formulation)
        limits[key] = max(limits.get(key, 0.0), s.timeout)
    return build_all(limits, memory_mb)


def _job_or_row(spec: RunSpec, built: Built, warm: dict[str, Any] | None, charge: bool
                ) -> Job | dict[str, Any]:
    """The run's job, or its failed row if its problem could not be built within its limits."""
    if built.failure is not None:
        status, reason = built.failure
        return failure_payload(spec, status, reason, built.seconds)
    if built.seconds >= spec.timeout:
        return failure_payload(spec, "time_limit", f"problem construction took "
                               f"{built.seconds:.3g} s, over the wall-clock limit of "
                               f"{spec.timeout:g} s", built.seconds)
    return Job(spec, warm, built.seconds if charge else 0.0)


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
    todo = _definable(todo, memory_mb)
    built = precompile(todo, memory_mb)
    dask = backend.startswith("dask")
    rows: list[dict[str, Any]] = []
    for phase in sorted({s.phase for s in todo}):
        # a Dask worker builds the problem itself, inside the run's clock: charge nothing here
        items = [_job_or_row(s, built[(s.problem, s.formulation)], _warm_data(store, s),
                             charge=not dask) for s in todo if s.phase == phase]
        batch = [j for j in items if isinstance(j, Job)]
        results: Iterable[dict[str, Any]]
        if dask:
            from robobench.bench.dask_backend import run_dask

            results = run_dask(batch, backend.partition(":")[2], memory_mb)
        else:
            results = run_isolated(batch, jobs, memory_mb, on_start=on_start)
        unbuilt = [j for j in items if not isinstance(j, Job)]
        for payload in [*unbuilt, *results]:
            row = payload["row"]
            meta = built[(row["problem"], row["formulation"])].meta or {}
            for k, v in meta.items():
                if row.get(k) is None:
                    row[k] = v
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
