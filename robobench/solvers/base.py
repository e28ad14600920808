"""The Result contract and the adapter base class every solver implements.

A solver sees only the :class:`~robobench.nlp.NLP` interface and fills one :class:`Result`; it
never scores itself (kkt.py does) and never imports a problem module. Statuses are a closed set;
the backend's own code and text are kept in ``message`` and ``solver_specific``.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from robobench.errors import BadInput, did_you_mean
from robobench.nlp import NLP


class Status(str, enum.Enum):
    """The closed set of outcomes a Result may carry (the store keeps the string value)."""

    CONVERGED = "converged"
    ACCEPTABLE = "acceptable"
    MAX_ITER = "max_iter"
    INFEASIBLE = "infeasible"
    TIME_LIMIT = "time_limit"
    ERROR = "error"


@dataclass(frozen=True)
class OptionSpec:
    """One declared solver option: its type, default, what it does, and its allowed values
    (``choices``, or the range ``low``..``high``, inclusive unless ``low_open``), checked at the
    door like a problem's ParamSpec: ``-o tol=-1`` is refused, not handed to the solver."""

    type: type
    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False

    def convert(self, name: str, value: Any) -> Any:
        if isinstance(value, str) and self.type is not str:
            try:
                if self.type is bool:
                    low = value.lower()
                    if low not in ("1", "0", "true", "false", "yes", "no"):
                        raise ValueError
                    value = low in ("1", "true", "yes")
                elif self.type is int:
                    value = int(float(value)) if float(value).is_integer() else int(value)
                else:
                    value = self.type(value)
            except ValueError:
                raise BadInput(f"option {name!r} expects {self.type.__name__}, "
                               f"got {value!r}") from None
        elif self.type is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        elif self.type is int and isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, self.type):
            raise BadInput(f"option {name!r} expects {self.type.__name__}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise BadInput(f"option {name!r} must be one of {', '.join(map(str, self.choices))}; "
                           f"got {value!r}{did_you_mean(str(value), map(str, self.choices))}")
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            raise BadInput(f"option {name!r} must be {'>' if self.low_open else '>='} "
                           f"{self.low:g}, got {value!r}")
        if self.high is not None and value > self.high:
            raise BadInput(f"option {name!r} must be <= {self.high:g}, got {value!r}")
        return value


#: options every adapter accepts (mapped onto its own names)
COMMON_OPTIONS: dict[str, OptionSpec] = {
    "max_iter": OptionSpec(int, 3000, "iteration budget (outer iterations for AL)", low=0),
    "tol": OptionSpec(float, 1e-8, "the solver's own convergence tolerance", low=0.0,
                      low_open=True),
    "max_time": OptionSpec(float, 300.0, "the solver's own time budget in seconds", low=0.0),
    "verbose": OptionSpec(bool, False, "print the solver's own log"),
}


@dataclass
class Result:
    """What a solve returns. Multipliers follow robobench's sign convention (nlp.py)."""

    status: Status
    message: str
    x: np.ndarray
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    f: float = float("nan")
    iterations: int = 0
    inner_iterations: int = 0
    cg_iterations: int = 0
    counters: dict[str, int] = field(default_factory=dict)
    wall_time: float = 0.0
    cpu_time: float = 0.0
    solver: str = ""
    solver_version: str = ""
    library_version: str = ""
    #: per-iteration rows: iteration, f, inf_pr, inf_du, n_grad, time (+ solver-specific keys)
    trace: list[dict[str, float]] = field(default_factory=list)
    #: how the counters were obtained ("nlp-counters" or "plugin-stats")
    counting: str = "nlp-counters"
    solver_specific: dict[str, Any] = field(default_factory=dict)


class Solver:
    """Adapter base: declares its options and capabilities as class attributes.

    Subclasses implement :meth:`_solve`; :meth:`solve` checks options at the door, times only
    the solve (setup that is not the solver's work stays outside), and fills the common fields.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    options: ClassVar[dict[str, OptionSpec]] = {}
    #: whether the adapter can use given multipliers (primal-dual warm start)
    accepts_duals: ClassVar[bool] = False

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """(True, "") or (False, one-line reason)."""
        return True, ""

    @classmethod
    def versions(cls) -> tuple[str, str]:
        """(solver version, library version)."""
        return "", ""

    @classmethod
    def all_options(cls) -> dict[str, OptionSpec]:
        return {**COMMON_OPTIONS, **cls.options}

    @classmethod
    def check_options(cls, given: Mapping[str, Any]) -> dict[str, Any]:
        """Validate and convert user options; unknown ones are a BadInput with a suggestion."""
        specs = cls.all_options()
        out = {k: s.default for k, s in specs.items()}
        for k, v in given.items():
            if k not in specs:
                raise BadInput(f"unknown option {k!r} for solver {cls.name!r}"
                               f"{did_you_mean(k, specs)}")
            out[k] = specs[k].convert(k, v)
        return out

    def prepare(self, nlp: NLP, options: Mapping[str, Any] | None = None) -> None:
        """Do, ahead of the runs, the set-up a solve would do outside its timer (an adapter
        that builds and caches a solver object per problem, e.g. CasADi's nlpsol, builds it
        here). The harness calls it in the driver before forking a run, so that the runs
        inherit it; the default does nothing. Must not change what a solve returns."""
        return None

    def solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None = None,
              lam_x0: np.ndarray | None = None, options: Mapping[str, Any] | None = None
              ) -> Result:
        opts = self.check_options(options or {})
        x0 = np.clip(np.asarray(x0, float).copy(), nlp.lbx, nlp.ubx)
        nlp.counters.reset()
        w0, c0 = time.perf_counter(), time.process_time()
        res = self._solve(nlp, x0, lam_g0, lam_x0, opts)
        res.wall_time = res.wall_time or time.perf_counter() - w0
        res.cpu_time = res.cpu_time or time.process_time() - c0
        if res.counting == "nlp-counters":
            res.counters = nlp.counters.as_dict()
        res.solver = self.name
        res.solver_version, res.library_version = self.versions()
        if res.x is not None and np.all(np.isfinite(res.x)) and not np.isfinite(res.f):
            res.f = nlp.f_raw(res.x)
        return res

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        raise NotImplementedError


#: set by the harness inside a worker process: called with every trace row, so that the last
#: row survives a crash or a hang of the solver (it is kept in shared memory by the driver)
TRACE_HOOK: Callable[[dict[str, float]], None] | None = None


class Tracer:
    """Collects trace rows with elapsed time from a fixed start (an adapter's callback)."""

    def __init__(self, nlp: NLP):
        self.nlp = nlp
        self.t0 = time.perf_counter()
        self.rows: list[dict[str, float]] = []

    def add(self, iteration: int, f: float, inf_pr: float, inf_du: float, **extra: float) -> None:
        row = {"iteration": int(iteration), "f": float(f), "inf_pr": float(inf_pr),
               "inf_du": float(inf_du), "n_grad": int(self.nlp.counters.n_grad),
               "time": time.perf_counter() - self.t0}
        row.update({k: float(v) for k, v in extra.items()})
        self.rows.append(row)
        if TRACE_HOOK is not None:
            TRACE_HOOK(row)
