"""Dask distributed backend: the same isolated runs, scheduled on a cluster.

Each task runs :func:`robobench.bench.executor.run_isolated` on one job inside a Dask worker,
so a run still gets its own forked process with the wall-clock limit and memory cap: a crash
takes down that fork, never the Dask worker. Results come back to the driver, which alone
writes the store (the same rows and run_keys as the local backends). ``local:N`` starts a
LocalCluster of N single-threaded worker processes on this machine.

Plugins: a Dask worker is its own process, so what the driver registered in memory is not
there. Entry-point plugins load themselves in the worker (the registries load them on first
use); plugin files (``--plugin``, a suite's ``plugins``) are handed to every task, which loads
them before its run. On a cluster, those paths must exist on the workers (a shared filesystem).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from robobench.bench.executor import Job, failure_payload, run_isolated
from robobench.errors import BadInput


def _run_one(job: Job, memory_mb: int, plugin_files: list[str]) -> dict[str, Any]:
    from robobench.bench.environment import set_thread_defaults
    from robobench.bench.runner import precompile
    from robobench.plugins import load_files

    set_thread_defaults(1)
    try:
        load_files(plugin_files)
    except BadInput as exc:  # e.g. the file is not on this worker: that run fails, not the study
        return failure_payload(job.spec, "error", f"plugin on Dask worker: {exc}")
    try:  # compile in the worker process, once per problem: its forked runs inherit it
        precompile([job.spec])
    except Exception:  # noqa: BLE001 - the forked run reports the same failure as its row
        pass
    return next(iter(run_isolated([job], 1, memory_mb)))


def run_dask(jobs: list[Job], address: str, memory_mb: int) -> Iterator[dict[str, Any]]:
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise BadInput("--dask needs dask and distributed (pip install 'robobench[dask]')"
                       ) from None
    # workers must be allowed to fork the per-run processes
    dask.config.set({"distributed.worker.daemon": False})
    cluster = None
    if address.startswith("local"):
        _, _, n = address.partition(":")
        try:
            n_workers = int(n or 2)
        except ValueError:
            raise BadInput(f"--dask {address!r}: expected local:N") from None
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=10)
        except OSError as exc:
            raise BadInput(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    try:
        from robobench.plugins import loaded_files

        files = loaded_files()
        futures = [client.submit(_run_one, job, memory_mb, files, pure=False) for job in jobs]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
