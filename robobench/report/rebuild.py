"""Problems and solutions rebuilt from stored rows, for figures drawn from the store.

A run row holds its problem id and its solution ``x`` (``Store.runs(heavy=True)``); the
problem's builder gives the :class:`~robobench.nlp.ProblemDef` (collocation layout, variable
blocks, contact planes, targets). Building a definition only creates CasADi expressions: no NLP
is compiled and no solver is run, so the report stays a pure reader of the store (DESIGN.md:
data flows one way).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from robobench.nlp import ProblemDef
from robobench.report import tables as T


@functools.lru_cache(maxsize=32)
def definition(problem_id: str) -> ProblemDef:
    """The ProblemDef of a stored problem id (expressions only: nothing is compiled).

    Cached because a report draws several runs of one problem and building a robot problem
    differentiates nothing but still walks the kinematic tree symbolically.
    """
    from robobench.problems.registry import parse_problem_id

    spec, params, canon = parse_problem_id(problem_id)
    d = spec.builder(**params)
    d.params = dict(params)
    d.name = canon
    d.family = spec.family
    return d


def definition_or_none(problem_id: str) -> ProblemDef | None:
    """definition(), or None for an id the registry no longer accepts (a store outlives
    renamed problems and parameters; one such id must not cost the whole section)."""
    from robobench.errors import BadInput

    try:
        return definition(problem_id)
    except (BadInput, ValueError):
        return None


def load_robot(name: str) -> Any:
    """The robot model (Pinocchio, cached by problems.robots)."""
    from robobench.problems.robots import load_robot

    return load_robot(name)


def solution(run: Mapping[str, Any]) -> np.ndarray | None:
    """The stored x of a run as a float array, or None (error runs store none)."""
    x = run.get("x")
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    arr = np.asarray(x, dtype=float).reshape(-1)
    return arr if arr.size and np.all(np.isfinite(arr)) else None


def problem_param(problem_id: str, name: str) -> str | None:
    """A parameter's value as spelled in a canonical problem id (no registry needed)."""
    m = re.search(rf"(?:^|[:,]){re.escape(name)}=([^,]*)", problem_id)
    return m.group(1) if m else None


def without_param(problem_id: str, name: str) -> str:
    head, _, rest = problem_id.partition(":")
    kept = [p for p in rest.split(",") if p and not p.startswith(f"{name}=")]
    return head + (":" + ",".join(kept) if kept else "")


def short_problem(problem_id: str, drop: Sequence[str] = ("poly=standard", "robot=lwr4",
                                                          "friction=none", "T=2.0", "T=1.0",
                                                          "force=10.0")) -> str:
    """The id without parameters at their usual values, for titles."""
    head, _, rest = problem_id.partition(":")
    kept = [p for p in rest.split(",") if p and p not in drop]
    return head + (":" + ",".join(kept) if kept else "")


def config_of(run: Mapping[str, Any]) -> str:
    """The config label of a run: the report's ``config`` column, else solver[options]."""
    cfg = run.get("config")
    if isinstance(cfg, str) and cfg:
        return cfg
    from robobench.report.profiles import parse_options

    opts = parse_options(run.get("solver_options"))
    inner = ",".join(f"{k}={v}" for k, v in sorted(opts.items()))
    return f"{run.get('solver', '')}[{inner}]" if inner else str(run.get("solver", ""))


def run_summary(run: Mapping[str, Any]) -> str:
    """'ipopt: converged (solved), f = 0.86, 74 gradients, 122 ms' for captions and titles."""
    solved = bool(run.get("solved"))
    verdict = "solved" if solved else f"not solved: {run.get('verify_reason') or '—'}"
    n_grad = run.get("n_grad")
    ng = "—" if n_grad is None or not np.isfinite(float(n_grad)) else f"{int(n_grad)}"
    f = run.get("f")
    fs = "—" if f is None or not np.isfinite(float(f)) else f"{float(f):.6g}"
    return (f"{config_of(run)}: status {run.get('status', '')} ({verdict}), f = {fs}, "
            f"{ng} gradient evaluations, {T.fmt_time(float(run.get('wall_time') or np.nan))}")


def n_of(problem_id: str) -> float:
    """The collocation size N spelled in a problem id (inf when it has none)."""
    v = problem_param(problem_id, "N")
    try:
        return float(v) if v is not None else math.inf
    except ValueError:
        return math.inf
