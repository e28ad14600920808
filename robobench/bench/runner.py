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

import itertools
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

# the verifier's lazily imported parts, imported here in the driver so that the forked workers
# inherit them: a first import inside every worker cost each run ~12 ms (arm-ig, verify in a
# fresh fork: 17.5 ms, 5.5 ms with these preloaded)
import robobench.kkt_mpcc  # noqa: F401
import robobench.problems.mpcc  # noqa: F401
import robobench.second_order  # noqa: F401
from robobench.bench.construction import Built, build_all, problem_family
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
    #: runs whose problem could not even be defined within their limits, as (spec, status,
    #: why): they are not run; execute_plan stores each as a failed row keyed with the
    #: ``undefined`` marker digest (RunSpec.mark_undefined), so nothing is silently dropped
    unbuilt: list[tuple[RunSpec, str, str]] = field(default_factory=list)


def _unbuildable(specs: list[RunSpec], memory_mb: int) -> dict[str, tuple[str, str]]:
    """Problems whose definition (needed for the run keys) cannot be built within the largest
    wall-clock limit of their runs and the memory cap: {problem: (status, why)}."""
    from robobench.bench.construction import define_within_limit

    limits: dict[str, float] = {}
    for s in specs:
        limits[s.problem] = max(limits.get(s.problem, 0.0), s.timeout)
    return {p: why for p, lim in sorted(limits.items())
            if (why := define_within_limit(p, lim, memory_mb)) is not None}


def _split_definable(specs: list[RunSpec], memory_mb: int
                     ) -> tuple[list[RunSpec], list[tuple[RunSpec, str, str]]]:
    """(specs whose problems can be defined in time, the others as (spec, status, why) with
    their keys marked undefined)."""
    failed = _unbuildable(specs, memory_mb)
    unbuilt = []
    for s in specs:
        if s.problem in failed:
            s.mark_undefined()
            unbuilt.append((s, *failed[s.problem]))
    return [s for s in specs if s.problem not in failed], unbuilt


def _again(rerun: str, status: str, verified: bool) -> bool:
    """Whether a stored run is run again under the ``rerun`` mode."""
    return (rerun == "all"
            or rerun == "failed" and (status == "error" or not verified)
            or rerun == "timeouts" and status == "time_limit")


def plan(specs: Iterable[RunSpec], store: Store, rerun: str = "none",
         memory_mb: int = 0) -> RunPlan:
    """Decide what runs: stored runs are skipped unless ``rerun`` selects them; runs whose
    problem cannot be defined within their limits are set aside (``unbuilt``), unless their
    failed rows are already stored (then they are skipped like any stored run)."""
    definable, unbuilt = _split_definable(list(specs), memory_mb)
    specs = _dedupe(definable)
    stored = store.read_status([s.key for s in specs] + [s.key for s, _, _ in unbuilt])
    out = RunPlan()
    for s, status, why in unbuilt:
        if s.key in stored and not _again(rerun, *stored[s.key]):
            out.skipped.append(s)
        else:
            out.unbuilt.append((s, status, why))
    availability = {name: get_solver(name).available() for name in {s.solver for s in specs}}
    for s in specs:
        if s.key in stored and not _again(rerun, *stored[s.key]):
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
                 on_start: Callable[[Job], None] | None = None,
                 unbuilt: Iterable[tuple[RunSpec, str, str]] = ()) -> list[dict[str, Any]]:
    """Run the specs phase by phase; every finished run is stored before the next is read.
    ``unbuilt`` (RunPlan.unbuilt) and the specs of ``todo`` whose problems cannot be defined
    in time are stored as failed rows first. ``on_start(job)`` is called as each run's worker
    starts (local backends only)."""
    store.ensure_writable()
    unbuilt = list(unbuilt)
    solvers = sorted({s.solver for s in todo} | {u[0].solver for u in unbuilt})
    env = capture({s: get_solver(s).versions() for s in solvers
                   if get_solver(s).available()[0]})
    env_id = store.write_environment(env)
    todo, undefined = _split_definable(todo, memory_mb)
    rows: list[dict[str, Any]] = []
    for spec, status, why in [*unbuilt, *undefined]:
        payload = failure_payload(spec, status, why, spec.timeout)
        payload["row"].update(problem_family(spec.problem))
        _store(payload, store, env_id, env)
        rows.append(payload["row"])
        if on_done:
            on_done(payload["row"])
    built = precompile(todo, memory_mb)
    dask = backend.startswith("dask")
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
        # chained, not unpacked into a list: a list would wait for the whole batch, and a
        # study stopped midway (killed, out of time) would lose every run it had finished
        for payload in itertools.chain(unbuilt, results):
            row = payload["row"]
            meta = built[(row["problem"], row["formulation"])].meta or {}
            for k, v in meta.items():
                if row.get(k) is None:
                    row[k] = v
            _store(payload, store, env_id, env)
            rows.append(row)
            if on_done:
                on_done(row)
    return rows


def _store(payload: dict[str, Any], store: Store, env_id: str, env: dict[str, Any]) -> None:
    """Write one run's row and trace, stamped with the environment it ran in."""
    row = payload["row"]
    row["env_id"] = env_id
    row["git_commit"] = env["git_commit"]
    row["host"] = env["host"]
    t_w = time.perf_counter()
    store.write_run(row, payload.get("trace", []))
    row["harness_time"] = (row.get("harness_time") or 0.0) + time.perf_counter() - t_w


def _warm_data(store: Store, spec: RunSpec) -> dict[str, Any] | None:
    if spec.start != "warm":
        return None
    return store.read_run(spec.warm_from)
