"""Environment capture: versions of every solver and library, machine, threads, git commit.

Stored once per distinct environment (store.write_environment) and referenced by ``env_id``
from every run row, so a report can say exactly what produced each number.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata as md
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

PACKAGES = ("robobench", "casadi", "pin", "example-robot-data", "cyipopt", "numpy", "scipy",
            "pandas", "pyarrow", "matplotlib", "click", "rich", "dask", "distributed")


def set_thread_defaults(n: int = 1) -> None:
    """One BLAS/OpenMP thread per worker unless the user chose otherwise (benchmarks on a
    2-core machine must not oversubscribe). Must run before numpy is imported."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, str(n))


def thread_settings() -> str:
    return ",".join(f"{v}={os.environ.get(v, '')}" for v in THREAD_VARS)


def git_commit() -> str:
    here = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
                             capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _blas() -> str:
    import numpy  # noqa: F401 - load numpy's BLAS so that threadpoolctl can see it
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return "; ".join(f"{i.get('internal_api')} {i.get('version')} "
                     f"({i.get('num_threads')} threads, {i.get('filepath', '').split('/')[-1]})"
                     for i in threadpool_info()) or "unknown"


def capture(solver_versions: dict[str, tuple[str, str]] | None = None) -> dict[str, Any]:
    pkgs = {}
    for p in PACKAGES:
        try:
            pkgs[p] = md.version(p)
        except md.PackageNotFoundError:
            pkgs[p] = ""
    return {
        "packages": pkgs,
        "solvers": {k: {"solver": v[0], "library": v[1]} for k, v in
                    (solver_versions or {}).items()},
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "blas": _blas(),
        "threads": thread_settings(),
        "git_commit": git_commit(),
        "host": platform.node(),
        "date": _dt.date.today().isoformat(),
    }
