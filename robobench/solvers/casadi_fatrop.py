"""Fatrop through CasADi, with the problem's stage structure where it has one.

Fatrop (structure-exploiting interior point for optimal control) factorises the KKT system
stage by stage (a Riccati recursion), in time linear in the horizon. It has to be told the
stages: CasADi's interface takes either the explicit dimensions (``structure_detection =
'manual'`` with N and per stage nx, nu, ng; variables ordered x_0, u_0, x_1, ..., constraints
ordered gap_0, path_0, gap_1, ..., the gap rows having the identity on x_{k+1}), or detects them
from the Jacobian's pattern (``'auto'``, with the equality rows marked), or none (the whole NLP
as one dense stage, N = 0, which is correct but slow: arm-reach:N=50 took 46 s against
casadi-ipopt's 0.06 s before issue 12).

Option ``structure``:

- ``auto`` (default): ``stages`` on problems with ``nlp.stages`` (robobench/nlp_stages.py; the
  collocation's trajectory problems in the standard basis), ``none`` on the others;
- ``stages``: the explicit dimensions from ``nlp.stages``, the NLP permuted into Fatrop's order
  and the gap rows scaled so that their coefficient on x_{k+1} is +1 (an error on problems
  without stages);
(CasADi's own detection, ``structure_detection = 'auto'`` with the equality markers, was tried
on the same order: it refuses the collocation's pattern on arm-reach and arm-two-walls, so it is
not offered.)
- ``none``: as before issue 12.

The mode used is ``solver_specific["structure"]``, the dimensions Fatrop ran with
``solver_specific["stage_dims"]`` (its stats' nx/nu/ng), and Fatrop's own timers
``solver_specific["fatrop_timings"]`` (seconds: ``time_total``, ``compute_sd_time`` -- the
Riccati search direction --, ``eval_hess_time``, ...), so that its linear algebra can be told
from the evaluations and from CasADi's layer (wall_time - time_total) without rerunning.
Results are mapped back to the NLP's order and sign before anything else sees them.

Counting: one-to-one. Fatrop has no time limit and calls no iteration callback: max_time is
not enforced by the solver (the runner's wall-clock limit still applies) and the trace is
empty. It ignores lam_g0/lam_x0 (observed), so warm starts are primal only: 'primal' keeps
x0 near its bounds (bound_push/bound_frac 1e-9) and starts the barrier at mu_init 1e-6.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from robobench.errors import BadInput
from robobench.nlp import NLP
from robobench.solvers.base import OptionSpec, Status
from robobench.solvers.casadi_base import (
    WARM_PRIMAL_CHOICES,
    WARM_PRIMAL_DOC,
    CasadiSolver,
    Reorder,
    _lib_version,
)
from robobench.solvers.ipopt import WARM_MU, WARM_PUSH

#: Fatrop's IpSolverReturnFlag (fatrop/ip_algorithm/ip_algorithm.hpp of 1.1.8; 0, 1 and 2 checked
#: by experiment: a run stopped by acceptable_iter reports 2), read from fatrop_flag()
FATROP_STATUS: dict[int, tuple[str, Status]] = {
    0: ("Success", Status.CONVERGED),
    1: ("MaxIterExceeded", Status.MAX_ITER),
    2: ("StopAtAcceptablePoint", Status.ACCEPTABLE),
    3: ("LocalInfeasibility", Status.INFEASIBLE),
    4: ("LineSearchFailed", Status.ERROR),
    5: ("ErrorInStepComputation", Status.ERROR),
    6: ("Unknown", Status.ERROR),
}

STRUCTURES = ("auto", "stages", "none")


def fatrop_flag(stats: dict[str, Any]) -> int | None:
    """Fatrop's own IpSolverReturnFlag, ``stats["fatrop"]["return_flag"]``.

    Not CasADi's ``stats["return_status"]``: with Fatrop 1.1.8 through CasADi 3.8.2 that is 0 on
    success and 1 on every failure (observed: 1 for MaxIterExceeded and for
    StopAtAcceptablePoint, whose return_flag is 1 and 2), so reading it reported every stop at
    an acceptable point as max_iter.
    """
    flag = (stats.get("fatrop") or {}).get("return_flag")
    if isinstance(flag, (int, np.integer)):
        return int(flag)
    rs = stats.get("return_status")
    return int(rs) if isinstance(rs, (int, np.integer)) and int(rs) == 0 else None


def structure_mode(nlp: NLP, requested: str) -> str:
    """The mode a run uses: ``auto`` resolves to ``stages`` where the NLP has stages."""
    if requested == "auto":
        return "stages" if getattr(nlp, "stages", None) is not None else "none"
    if requested == "stages" and getattr(nlp, "stages", None) is None:
        why = getattr(nlp, "stages_reason", "") or "the problem declares none"
        raise BadInput(f"casadi-fatrop structure={requested}: {nlp.name} has no stage "
                       f"structure ({why})")
    return requested


class CasadiFatrop(CasadiSolver):
    """Fatrop through CasADi (module docstring)."""

    name: ClassVar[str] = "casadi-fatrop"
    description: ClassVar[str] = "Fatrop through CasADi (the problem's stages where it has them)"
    plugin: ClassVar[str] = "fatrop"
    accepts_duals: ClassVar[bool] = False
    uses_callback: ClassVar[bool] = False
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_PRIMAL_DOC, WARM_PRIMAL_CHOICES),
        "mu_init": OptionSpec(float, 0.0, "initial barrier parameter; 0 = Fatrop's default, "
                              "or 1e-6 for a primal warm start"),
        "structure": OptionSpec(str, "auto", "stage structure passed to Fatrop: auto (stages "
                                "where the problem has them), stages, none (one stage)",
                                STRUCTURES),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _lib_version("fatrop")

    def reorder(self, nlp: NLP, opts: dict[str, Any]) -> Reorder | None:
        mode = structure_mode(nlp, opts["structure"])
        self._mode = mode
        if mode == "none":
            return None
        st = nlp.stages
        row = st.row_order()
        scale = np.ones(row.size)
        gap_rows = np.concatenate(st.gap) if st.gap else np.zeros(0, np.int64)
        scale[np.isin(row, gap_rows)] = 1.0 / st.gap_sign  # coefficient +1 on x_{k+1}
        return Reorder(var=st.var_order(), row=row, row_scale=scale)

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        fat: dict[str, Any] = {"tol": opts["tol"], "max_iter": opts["max_iter"]}
        if not opts["verbose"]:
            fat["print_level"] = 0
        if warm == "primal":
            fat.update({"bound_push": WARM_PUSH, "bound_frac": WARM_PUSH, "mu_init": WARM_MU})
        if opts["mu_init"] > 0:
            fat["mu_init"] = opts["mu_init"]
        out: dict[str, Any] = {"fatrop": fat}
        mode = getattr(self, "_mode", "none")
        if mode == "stages":
            dims = nlp.stages.dims()
            out.update({"structure_detection": "manual", "N": nlp.stages.count - 1, **dims})
        return out

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        flag = fatrop_flag(stats)
        if flag in FATROP_STATUS:
            return FATROP_STATUS[flag][1]
        return super().status(stats, opts, time_hit, wall)

    def status_text(self, stats: dict[str, Any]) -> str:
        flag = fatrop_flag(stats)
        if flag is not None:
            return f"{FATROP_STATUS.get(flag, ('unknown flag', None))[0]} ({flag})"
        return str(stats.get("return_status") or "")

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        flag = fatrop_flag(stats)
        dims = {k: [int(v) for v in stats[k]] for k in ("nx", "nu", "ng") if k in stats}
        fat = stats.get("fatrop") or {}
        timings = {k: float(v) for k, v in fat.items() if "time" in k}
        return {"return_code": flag,
                "max_time_enforced": False, "stages": int(stats.get("N", -1)) + 1,
                "structure": getattr(self, "_mode", "none"), "stage_dims": dims,
                "fatrop_timings": timings}
