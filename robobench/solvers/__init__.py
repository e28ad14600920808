"""Solver registry: adapter name -> class, imported lazily so that listing solvers never needs
an optional backend to import."""

from __future__ import annotations

import importlib
import os

from robobench.errors import BadInput, did_you_mean
from robobench.solvers.base import Result, Solver, Status

#: name -> "module:Class"; modules are imported on first use
_REGISTRY: dict[str, str] = {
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


def _plugins() -> None:
    """Extra adapters from ROBOBENCH_SOLVER_PLUGINS="name=module:Class,...": how tests hand
    their fault-injection solvers to a ``robobench`` subprocess (never set in normal use)."""
    for item in filter(None, os.environ.get("ROBOBENCH_SOLVER_PLUGINS", "").split(",")):
        name, _, target = item.partition("=")
        if name and ":" in target:
            _REGISTRY[name.strip()] = target.strip()


def register_solver(name: str, target: str) -> None:
    """Add an adapter ("module:Class"); used by tests for fault-injection solvers."""
    _REGISTRY[name] = target


def solver_names() -> list[str]:
    return list(_REGISTRY)


def get_solver(name: str) -> type[Solver]:
    """The adapter class for ``name``; BadInput (with a suggestion) for an unknown name."""
    if name not in _REGISTRY:
        raise BadInput(f"unknown solver {name!r}{did_you_mean(name, _REGISTRY)}")
    mod, _, cls = _REGISTRY[name].partition(":")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:  # a missing optional backend: report, never crash the listing
        return _unavailable(name, f"cannot import {mod}: {exc}")
    return getattr(module, cls)


def _unavailable(name: str, reason: str) -> type[Solver]:
    class Unavailable(Solver):
        @classmethod
        def available(cls) -> tuple[bool, str]:
            return False, reason

    Unavailable.name = name
    return Unavailable


_plugins()

__all__ = ["BadInput", "Result", "Solver", "Status", "get_solver", "register_solver",
           "solver_names"]
