"""Run specifications: what one run is, its deterministic key, and solver strings.

A solver may be written with options, ``al[inner=lbfgsb,warm=lsq]``, in suites and on the
command line (benchopt's ``-s solver[param=value]``). A :class:`RunSpec` is fully resolved:
canonical problem id, formulation, solver name and options, start, seed, disturbance, and for
warm starts the key of the stored run whose solution is the start.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from robobench.bench.store import run_key
from robobench.errors import BadInput

STARTS = ("reference", "random", "warm")
#: the problem digest of a run whose problem could not be defined within its limits: its row
#: is stored under this marker, so a rerun with the same limits skips it and a larger limit
#: (which defines the problem, hence a real digest) runs it
UNDEFINED_DIGEST = "undefined"
MPCC_HOMOTOPY = "relax-homotopy"


def transcription(formulation: str) -> str:
    """The formulation the NLP is compiled with: a homotopy compiles its Scholtes relaxation
    once (eps is a parameter, moved by ``NLP.with_eps``), every other formulation is itself."""
    return "scholtes:1" if formulation == MPCC_HOMOTOPY else formulation


def parse_solver_string(text: str) -> tuple[str, dict[str, str]]:
    """``'al[inner=tron,warm=lsq]'`` -> ``('al', {'inner': 'tron', 'warm': 'lsq'})``."""
    text = text.strip()
    if "[" not in text:
        return text, {}
    if not text.endswith("]"):
        raise BadInput(f"solver {text!r}: expected name[k=v,...]")
    name, _, inner = text[:-1].partition("[")
    opts: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in inner.split(","))):
        k, eq, v = item.partition("=")
        if not eq or not k.strip():
            raise BadInput(f"solver {text!r}: option {item!r} is not of the form k=v")
        opts[k.strip()] = v.strip()
    return name.strip(), opts


def parse_kv(items: tuple[str, ...] | list[str]) -> dict[str, str]:
    """``['k=v', ...]`` from repeated --option flags."""
    out = {}
    for item in items:
        k, eq, v = item.partition("=")
        if not eq or not k.strip():
            raise BadInput(f"option {item!r} is not of the form k=v")
        out[k.strip()] = v.strip()
    return out


@dataclass
class RunSpec:
    study: str
    problem: str              # canonical id
    solver: str
    options: dict[str, Any] = field(default_factory=dict)   # converted by the adapter
    formulation: str = "product-eq"
    start: str = "random"
    seed: int = 0
    disturbance: float = 0.0
    warm_from: str = ""        # run_key of the stored run whose solution starts this one
    timeout: float = 120.0
    #: "phase" orders dependent runs: references (0) before warm starts (1)
    phase: int = 0
    #: the key, computed once (in the driver) and carried to the workers with the spec, so
    #: that a worker never recomputes it against another machine's solver versions
    _key: str = field(default="", init=False, repr=False, compare=False)

    def key_fields(self, digest: str | None = None) -> dict[str, Any]:
        """What identifies a run: the spec (timeout and phase do not count) plus what was
        solved, the problem's digest (``digest`` if given) and the solver's version
        (docs/results.md)."""
        from robobench.problems.registry import problem_digest
        from robobench.solvers import solver_version

        d = asdict(self)
        for k in ("timeout", "phase", "_key"):
            d.pop(k)
        d["problem_digest"] = problem_digest(self.problem) if digest is None else digest
        d["solver_version"] = solver_version(self.solver)
        return d

    def mark_undefined(self) -> None:
        """Key this run with :data:`UNDEFINED_DIGEST`: its problem has no definition to hash."""
        self._key = run_key(self.key_fields(UNDEFINED_DIGEST))

    @property
    def key(self) -> str:
        if not self._key:
            self._key = run_key(self.key_fields())
        return self._key

    def options_json(self) -> str:
        return json.dumps(self.options, sort_keys=True, default=str)

    def label(self) -> str:
        opts = ",".join(f"{k}={v}" for k, v in sorted(self.options.items()))
        solver = f"{self.solver}[{opts}]" if opts else self.solver
        extra = f" d={self.disturbance:g}" if self.disturbance else ""
        return f"{self.problem} {solver} {self.start}#{self.seed}{extra}"
