"""Solver registry: adapter name -> class, imported lazily so that listing solvers never needs
an optional backend to import.

Adapters come from the built-in table below, from installed plugins (entry points of group
``robobench.solvers``: ``name = "module:Class"``, loaded lazily like the built-ins) and from
plugin files calling :func:`register_solver` (``robobench/plugins.py``). A name registered twice
from two places is refused, naming both.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path

from robobench.errors import BadInput, did_you_mean
from robobench.solvers.base import Result, Solver, Status

#: name -> "module:Class"; modules are imported on first use
BUILTIN: dict[str, str] = {
    "al": "robobench.solvers.al.solver:ALSolver",
    "ipopt": "robobench.solvers.ipopt:IpoptSolver",
    "slsqp": "robobench.solvers.scipy_solvers:SLSQPSolver",
    "trust-constr": "robobench.solvers.scipy_solvers:TrustConstrSolver",
    "casadi-ipopt": "robobench.solvers.casadi_solvers:CasadiIpopt",
    "casadi-sqpmethod": "robobench.solvers.casadi_solvers:CasadiSqpmethod",
    "casadi-uno": "robobench.solvers.casadi_solvers:CasadiUno",
    "casadi-alpaqa": "robobench.solvers.casadi_solvers:CasadiAlpaqa",
    "casadi-fatrop": "robobench.solvers.casadi_solvers:CasadiFatrop",
}


@dataclass(frozen=True)
class _Entry:
    target: str | type[Solver]   # "module:Class" (imported on first use) or the class itself
    source: str                  # where it was registered from, for duplicate errors


_REGISTRY: dict[str, _Entry] = {name: _Entry(t, f"{t} (built in)") for name, t in BUILTIN.items()}
_entry_points_loaded = False


def register_solver(name: str, target: str | type[Solver], source: str | None = None) -> None:
    """Add an adapter: a ``Solver`` subclass or ``"module:Class"`` (imported on first use).

    A name already registered from elsewhere is a BadInput naming both; registering the same
    target again (a plugin file reached by two routes) is a no-op."""
    from robobench.plugins import source_of

    _load_entry_points()
    if isinstance(target, str):
        if ":" not in target:
            raise BadInput(f"solver {name!r}: target {target!r} is not of the form module:Class")
        src = source or target
    elif isinstance(target, type) and issubclass(target, Solver):
        src = source or source_of(target)
    else:
        raise BadInput(f"solver {name!r}: {target!r} is neither a Solver subclass nor "
                       "'module:Class'")
    old = _REGISTRY.get(name)
    if old is not None:
        if old.source == src:
            return
        raise BadInput(f"solver {name!r} is registered twice: by {old.source} and by {src}; "
                       "rename one of them")
    _REGISTRY[name] = _Entry(target, src)


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    from robobench.plugins import SOLVER_GROUP, describe, entry_points

    for ep in entry_points(SOLVER_GROUP):
        register_solver(ep.name, ep.value, source=describe(ep))


def solver_names() -> list[str]:
    _load_entry_points()
    return list(_REGISTRY)


def get_solver(name: str) -> type[Solver]:
    """The adapter class for ``name``; BadInput (with a suggestion) for an unknown name."""
    _load_entry_points()
    if name not in _REGISTRY:
        raise BadInput(f"unknown solver {name!r}{did_you_mean(name, _REGISTRY)}")
    target = _REGISTRY[name].target
    if not isinstance(target, str):
        return target
    mod, _, cls = target.partition(":")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:  # a missing optional backend: report, never crash the listing
        return _unavailable(name, f"cannot import {mod}: {exc}")
    try:
        return getattr(module, cls)
    except AttributeError:
        return _unavailable(name, f"{mod} has no class {cls!r}")


def adapter_sources(cls: type[Solver]) -> list[Path]:
    """The source files that make an adapter: the modules of its class and of its base classes
    in robobench.solvers, and for a module inside a sub-package (the al's
    robobench/solvers/al/) every module of that package, since the algorithm lives there."""
    here = Path(__file__).resolve().parent
    files: set[Path] = set()
    for mod in {cls.__module__} | {c.__module__ for c in cls.__mro__
                                   if c.__module__.startswith("robobench.solvers")}:
        src = inspect.getsourcefile(sys.modules[mod]) if mod in sys.modules else None
        if src is None:
            continue
        path = Path(src).resolve()
        package = path.parent
        if package != here and here in package.parents:
            files.update(package.glob("*.py"))
        else:
            files.add(path)
    return sorted(files)


def adapter_digest(cls: type[Solver]) -> str:
    """Short sha256 of :func:`adapter_sources`. Part of run keys because an adapter's code
    decides what is stored (a status mapping, a time check, the multipliers' signs, the al's
    whole algorithm): a corrected adapter must not reuse runs its faulty version stored.
    Empty where no source file can be read."""
    h = hashlib.sha256()
    try:
        for path in adapter_sources(cls):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    except (TypeError, OSError):
        return ""
    return h.hexdigest()[:10]


@functools.cache
def solver_version(name: str) -> str:
    """The adapter's versions as one string (part of run keys): ``"solver/library/adapter
    DIGEST"`` (:func:`adapter_digest`), or ``"unavailable"`` for an adapter that cannot run
    here."""
    cls = get_solver(name)
    if not cls.available()[0]:
        return "unavailable"
    return "/".join([*(str(v) for v in cls.versions()), f"adapter {adapter_digest(cls)}"])


def _unavailable(name: str, reason: str) -> type[Solver]:
    class Unavailable(Solver):
        @classmethod
        def available(cls) -> tuple[bool, str]:
            return False, reason

    Unavailable.name = name
    return Unavailable


__all__ = ["BadInput", "Result", "Solver", "Status", "adapter_digest", "adapter_sources",
           "get_solver", "register_solver", "solver_names", "solver_version"]
