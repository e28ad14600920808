"""Plugins: problems and solvers from outside robobench, reaching every process that runs.

Three routes into the one registry of each kind (``robobench.problems.registry`` and
``robobench.solvers``):

- **entry points** of installed distributions, the ecosystem's convention (pytest, benchopt):
  group ``robobench.problems`` names modules whose import registers problems
  (``@register_problem``); group ``robobench.solvers`` maps a solver name to its adapter class
  (``my-solver = "my_pkg.solver:MySolver"``). The registries load them on first use, in every
  process, so a Dask worker finds them exactly as the driver does.
- **plugin files**: ``--plugin FILE.py`` on the command line or ``plugins = [...]`` in a suite
  TOML. A file is imported once per process (under a module name derived from its path) and
  registers what it defines. Forked workers inherit it; Dask tasks receive
  :func:`loaded_files` and load them before their run (``bench/dask_backend.py``).
- **problem sources** (``nosbench:FILE.json``): problems read from files, no code at all
  (``robobench/problems/registry.py``).

A name registered twice from two different places is an error naming both (never a silent,
import-order-dependent overwrite); registering the same definition twice (the same file loaded
by two routes) is harmless.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import traceback
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from robobench.errors import BadInput

PROBLEM_GROUP = "robobench.problems"
SOLVER_GROUP = "robobench.solvers"

#: resolved path of every plugin file loaded in this process -> its module name
_FILES: dict[str, str] = {}


def _module_name(path: Path) -> str:
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"robobench_plugin_{stem}_{digest}"


def load_file(path: str | Path) -> ModuleType:
    """Import a plugin file once (later calls return the same module); BadInput if it is
    missing or raises, with the exception and the line of the plugin where it happened."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise BadInput(f"plugin file {str(path)!r} does not exist")
    if p.suffix != ".py":
        raise BadInput(f"plugin file {str(path)!r} is not a Python file (.py)")
    real = p.resolve()
    name = _FILES.get(str(real))
    if name is not None:
        return sys.modules[name]
    name = _module_name(real)
    spec = importlib.util.spec_from_file_location(name, real)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BadInput:
        del sys.modules[name]
        raise
    except Exception as exc:
        del sys.modules[name]
        raise BadInput(f"plugin {path}: {_where(exc, real)}") from None
    _FILES[str(real)] = name
    return module


def load_files(paths: list[str] | tuple[str, ...]) -> None:
    for p in paths:
        load_file(p)


def loaded_files() -> list[str]:
    """Resolved paths of the plugin files loaded in this process (handed to Dask tasks)."""
    return list(_FILES)


def _where(exc: BaseException, path: Path | None = None) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    if path is not None:
        frames = [f for f in frames if Path(f.filename) == path] or frames
    at = f" (line {frames[-1].lineno} of {frames[-1].filename})" if frames else ""
    return f"{type(exc).__name__}: {exc}{at}"


def entry_points(group: str) -> list[metadata.EntryPoint]:
    """The installed entry points of ``group``, sorted by name (deterministic order)."""
    return sorted(metadata.entry_points(group=group), key=lambda ep: ep.name)


def describe(ep: metadata.EntryPoint) -> str:
    """``entry point 'name = value' of distribution NAME VERSION``: where a plugin came from."""
    dist = getattr(ep, "dist", None)
    owner = f" of distribution {dist.name} {dist.version}" if dist is not None else ""
    return f"entry point {ep.name!r} = {ep.value!r}{owner}"


def load_problem_entry_points() -> None:
    """Import every module named in group ``robobench.problems`` (their import registers)."""
    for ep in entry_points(PROBLEM_GROUP):
        try:
            ep.load()
        except BadInput:
            raise
        except Exception as exc:
            raise BadInput(f"problem plugin {describe(ep)} failed to load: {_where(exc)}"
                           ) from None


def source_of(obj: Any) -> str:
    """Where a builder or class is defined, ``FILE:QUALNAME``: the same definition reached by
    two routes (a module imported by name and the same file loaded as a plugin) compares
    equal, two different definitions never do."""
    module = sys.modules.get(getattr(obj, "__module__", ""), None)
    file = getattr(module, "__file__", None)
    where = str(Path(file).resolve()) if file else getattr(obj, "__module__", "?")
    return f"{where}:{getattr(obj, '__qualname__', repr(obj))}"
