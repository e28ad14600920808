"""Isolated execution: every run in its own forked worker process with hard limits.

Why fork: the driver compiles each problem's CasADi functions once, and a forked child
inherits them for free (a spawned one would re-import and re-differentiate, hundreds of ms).
The child gets a memory cap (RLIMIT_AS) and sends back pickled payloads over a pipe; the
driver enforces the wall-clock limit, and turns a crash (signal, non-zero exit, no payload),
a hang (timeout) or an exception into exactly one failed row. Nothing a child does can touch
the store or the other runs.

Two budgets per run. The run's wall-clock limit (``spec.timeout``) covers building its problem
(``Job.build_time``, the driver's one build charged to every run on it, plus the solver's
``prepare`` done in the driver before the fork, e.g. a CasADi nlpsol) and the solve; the
child sends the solver's payload as soon as the solve ends, and then the verification under its
own budget (``verify_timeout``, VERIFY_TIMEOUT by default) that starts when the solve payload
arrives. A verification that crashes or does not finish in time is stored as such: the solve's
point, status and counters are kept, ``verified`` is false and the reason says why.
"""

from __future__ import annotations

import faulthandler
import multiprocessing as mp
import os
import resource
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from robobench.bench.spec import RunSpec
from robobench.bench.worker import base_row, execute, prepare_for

DEFAULT_MEMORY_MB = 8192
#: seconds a run's verification may take after its solve (kkt.verify; its own budget)
VERIFY_TIMEOUT = 120.0


@dataclass
class Job:
    spec: RunSpec
    warm: dict[str, Any] | None = None
    #: seconds the driver spent building the run's problem (charged to the run's limit)
    build_time: float = 0.0


LAST_ROW_FIELDS = ("iteration", "f", "inf_pr", "inf_du", "n_grad", "time")


def _install_trace_hook(shared: Any) -> None:
    from robobench.solvers import base

    def hook(row: dict[str, float]) -> None:
        shared[0] = 1.0
        for i, k in enumerate(LAST_ROW_FIELDS, start=1):
            shared[i] = float(row.get(k, float("nan")))

    base.TRACE_HOOK = hook


def _last_row(shared: Any) -> str:
    if shared is None or shared[0] != 1.0:
        return "no trace row"
    vals = dict(zip(LAST_ROW_FIELDS, shared[1:], strict=True))
    return ("last trace row: " + ", ".join(f"{k}={v:.6g}" for k, v in vals.items()))


def _child(conn: Connection, job: Job, memory_mb: int, shared: Any = None,
           started: float | None = None) -> None:
    faulthandler.disable()  # a deliberate crash is reported by the driver, not dumped here
    if shared is not None:
        _install_trace_hook(shared)
    if memory_mb > 0:
        limit = memory_mb * 1024 * 1024
        try:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        except (ValueError, OSError):
            pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    # messages are tagged: ("solve", payload), then ("verification", fields); or one
    # ("final", payload) for a run that ended before or without a solve
    stage = ["none"]

    def send(message: dict[str, Any]) -> None:
        tag = "verification" if "verification" in message else "solve"
        conn.send((tag, message.get("verification", message)))
        stage[0] = tag

    try:
        payload = execute(job.spec, job.warm, send=send, started=started)
        failure = None
    except MemoryError:
        failure = ("MemoryError: the run exceeded the memory cap "
                   f"({memory_mb} MB)")
    except BaseException as exc:  # noqa: BLE001 - the child must always report
        failure = f"{type(exc).__name__}: {exc}"
    try:
        if failure is None and stage[0] == "none":  # an error row: execute sent nothing
            conn.send(("final", payload))
        elif failure is not None and stage[0] == "none":
            conn.send(("final", failure_payload(job.spec, "error", failure)))
        elif failure is not None and stage[0] == "solve":
            conn.send(("verification", {"verified": False, "solved": False,
                                        "verify_reason": f"verification failed: {failure}"}))
    except Exception as exc:  # unpicklable or broken pipe
        conn.send(("final", failure_payload(job.spec, "error",
                                            f"could not send the result: {exc}")))
    conn.close()
    os._exit(0)


def failure_payload(spec: RunSpec, status: str, reason: str, elapsed: float | None = None
                    ) -> dict[str, Any]:
    """The payload of a run that left no solve: its row says why (the driver adds the
    problem's metadata)."""
    row = base_row(spec)
    row.update(status=status, message=reason, error_reason=reason, verified=False,
               solved=False, second_order="skipped", second_order_reason="no point to test")
    if elapsed is not None:
        row["wall_time"] = elapsed
    return {"row": row, "trace": []}


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


@dataclass
class _Running:
    job: Job
    proc: Any
    t0: float
    shared: Any
    #: the solver's payload once it arrived (verification then has its own deadline)
    solved: dict[str, Any] | None = None
    t_solved: float = 0.0

    def deadline(self, verify_timeout: float) -> float:
        if self.solved is not None:
            return self.t_solved + verify_timeout
        return self.t0 + self.job.spec.timeout - self.job.build_time


def _verification_lost(run: _Running, why: str) -> dict[str, Any]:
    """The solve's payload, stored with a verification that did not happen."""
    payload = run.solved
    assert payload is not None
    payload["row"].update(verified=False, solved=False, verify_reason=why,
                          second_order="skipped", second_order_reason=why)
    return payload


def _finish(run: _Running, payload: dict[str, Any]) -> dict[str, Any]:
    row = payload["row"]
    row["build_time"] = run.job.build_time
    solve = row.get("wall_time") or 0.0
    # spawn + start + verify + row + transfer, the solve excluded (the driver's view)
    row["harness_time"] = max(0.0, time.perf_counter() - run.t0 - solve)
    return payload


def run_isolated(jobs: Iterable[Job], n_workers: int = 1, memory_mb: int = DEFAULT_MEMORY_MB,
                 on_start: Callable[[Job], None] | None = None,
                 verify_timeout: float = VERIFY_TIMEOUT) -> Iterator[dict[str, Any]]:
    """Yield one payload per job (in completion order), never raising for a job's failure."""
    ctx = mp.get_context("fork")
    pending = list(jobs)
    pending.reverse()
    running: dict[Any, _Running] = {}
    try:
        while pending or running:
            while pending and len(running) < max(1, n_workers):
                job = pending.pop()
                # the solver's set-up (a CasADi nlpsol) in the driver, inherited by the fork;
                # its seconds are charged to the run like the problem's construction
                job.build_time += prepare_for(job.spec)
                recv, send = ctx.Pipe(duplex=False)
                shared = ctx.RawArray("d", 1 + len(LAST_ROW_FIELDS))
                t0 = time.perf_counter()
                proc = ctx.Process(target=_child, daemon=True,
                                   args=(send, job, memory_mb, shared, t0 - job.build_time))
                proc.start()
                send.close()
                running[recv] = _Running(job, proc, t0, shared)
                if on_start:
                    on_start(job)
            now = time.perf_counter()
            deadline = min(r.deadline(verify_timeout) for r in running.values())
            ready = wait(list(running), timeout=max(0.0, deadline - now))
            for conn in ready:
                run = running[conn]
                try:
                    tag, message = conn.recv()
                except (EOFError, OSError):
                    run.proc.join(5)
                    code = run.proc.exitcode
                    why = (f"worker killed by {_signal_name(code)}" if code is not None
                           and code < 0 else f"worker exited with code {code} and no result")
                    tag, message = "lost", None
                if tag == "solve":
                    run.solved, run.t_solved = message, time.perf_counter()
                    continue  # the solve is in: now the verification, on its own clock
                del running[conn]
                conn.close()
                run.proc.join(5)
                if run.proc.is_alive():
                    run.proc.kill()
                if tag == "final":
                    payload = message
                elif tag == "verification" and run.solved is not None:
                    payload = run.solved
                    payload["row"].update(message)
                elif run.solved is not None:
                    payload = _verification_lost(run, f"verification failed: {why}")
                else:
                    payload = failure_payload(run.job.spec, "error",
                                              f"{why}; {_last_row(run.shared)}",
                                              time.perf_counter() - run.t0)
                yield _finish(run, payload)
            now = time.perf_counter()
            for conn, run in list(running.items()):
                if now < run.deadline(verify_timeout) or conn.poll():
                    continue  # in time, or its message is waiting to be read
                run.proc.kill()
                run.proc.join(5)
                conn.close()
                del running[conn]
                if run.solved is not None:
                    yield _finish(run, _verification_lost(
                        run, f"verification did not finish within {verify_timeout:g} s"))
                    continue
                spec = run.job.spec
                built = (f" (of which {run.job.build_time:.3g} s problem construction)"
                         if run.job.build_time else "")
                yield _finish(run, failure_payload(spec, "time_limit",
                              f"wall-clock limit of {spec.timeout:g} s{built} exceeded; "
                              f"worker killed; {_last_row(run.shared)}", now - run.t0))
    finally:
        for run in running.values():
            run.proc.kill()
        for conn in running:
            conn.close()
