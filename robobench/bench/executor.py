"""Isolated execution: every run in its own forked worker process with hard limits.

Why fork: the driver compiles each problem's CasADi functions once, and a forked child
inherits them for free (a spawned one would re-import and re-differentiate, hundreds of ms).
The child gets a memory cap (RLIMIT_AS) and sends back one pickled payload over a pipe; the
driver enforces the wall-clock limit, and turns a crash (signal, non-zero exit, no payload),
a hang (timeout) or an exception into exactly one failed row. Nothing a child does can touch
the store or the other runs.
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
from robobench.bench.worker import base_row, execute

DEFAULT_MEMORY_MB = 8192


@dataclass
class Job:
    spec: RunSpec
    warm: dict[str, Any] | None = None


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


def _child(conn: Connection, job: Job, memory_mb: int, shared: Any = None) -> None:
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
    try:
        payload = execute(job.spec, job.warm)
    except MemoryError:
        payload = _failure(job.spec, "error", "MemoryError: the run exceeded the memory cap "
                           f"({memory_mb} MB)")
    except BaseException as exc:  # noqa: BLE001 - the child must always report
        payload = _failure(job.spec, "error", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(payload)
    except Exception as exc:  # unpicklable or broken pipe
        conn.send(_failure(job.spec, "error", f"could not send the result: {exc}"))
    conn.close()
    os._exit(0)


def _failure(spec: RunSpec, status: str, reason: str, elapsed: float | None = None
             ) -> dict[str, Any]:
    row = base_row(spec)
    row.update(status=status, message=reason, error_reason=reason, verified=False,
               solved=False)
    if elapsed is not None:
        row["wall_time"] = elapsed
    return {"row": row, "trace": []}


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


def run_isolated(jobs: Iterable[Job], n_workers: int = 1, memory_mb: int = DEFAULT_MEMORY_MB,
                 on_start: Callable[[Job], None] | None = None) -> Iterator[dict[str, Any]]:
    """Yield one payload per job (in completion order), never raising for a job's failure."""
    ctx = mp.get_context("fork")
    pending = list(jobs)
    pending.reverse()
    running: dict[Any, tuple[Job, Any, Connection, float, Any]] = {}
    try:
        while pending or running:
            while pending and len(running) < max(1, n_workers):
                job = pending.pop()
                recv, send = ctx.Pipe(duplex=False)
                shared = ctx.RawArray("d", 1 + len(LAST_ROW_FIELDS))
                proc = ctx.Process(target=_child, args=(send, job, memory_mb, shared),
                                   daemon=True)
                proc.start()
                send.close()
                running[recv] = (job, proc, recv, time.perf_counter(), shared)
                if on_start:
                    on_start(job)
            now = time.perf_counter()
            deadline = min(r[3] + r[0].spec.timeout for r in running.values())
            ready = wait(list(running), timeout=max(0.0, deadline - now))
            for conn in ready:
                job, proc, recv, t0, shared = running.pop(conn)
                try:
                    payload = recv.recv()
                except (EOFError, OSError):
                    proc.join(5)
                    code = proc.exitcode
                    why = (f"worker killed by {_signal_name(code)}" if code is not None
                           and code < 0 else f"worker exited with code {code} and no result")
                    payload = _failure(job.spec, "error", f"{why}; {_last_row(shared)}",
                                       time.perf_counter() - t0)
                recv.close()
                proc.join(5)
                if proc.is_alive():
                    proc.kill()
                row = payload["row"]
                solve = row.get("wall_time") or 0.0
                # spawn + start + verify + row + transfer, the solve excluded (the driver's view)
                row["harness_time"] = max(0.0, time.perf_counter() - t0 - solve)
                yield payload
            now = time.perf_counter()
            for conn, (job, proc, recv, t0, shared) in list(running.items()):
                if now - t0 >= job.spec.timeout:
                    proc.kill()
                    proc.join(5)
                    recv.close()
                    del running[conn]
                    yield _failure(job.spec, "time_limit",
                                   f"wall-clock limit of {job.spec.timeout:g} s exceeded; "
                                   f"worker killed; {_last_row(shared)}", now - t0)
    finally:
        for _job, proc, recv, _, _ in running.values():
            proc.kill()
            recv.close()
