"""Stage structure of an optimal-control NLP (``nlp.stages``), for structure-exploiting solvers.

Why: an OCP solver (Fatrop, acados, ...) factorises the KKT system stage by stage, in time
linear in the horizon, where a general sparse solver sees one large matrix. It needs to know
which variables are the state at each grid point, which are the stage's other variables (its
"controls": for the collocation the higher coefficients, controls and point variables), which
rows close the gap between consecutive stages, and that every other row and every Hessian entry
stays within one stage.

A problem declares the partition in ``ProblemDef.stages`` (a :class:`StageSpec`: the state and
control variables of each stage and the gap rows of its part of g); :func:`derive_stages` checks
it against the compiled NLP's sparsity and assigns every other row of the compiled g (the pair
rows that the formulation added included) to the one stage whose variables it touches. Any
violation (a row or Hessian entry spanning two stages, a gap row that is not ``x_{k+1}``
entry by entry) leaves ``nlp.stages`` None, with the reason in ``nlp.stages_reason``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StageSpec:
    """What a problem declares: per stage k = 0..K, the indices into x of the state ``x[k]``
    and of the other variables ``u[k]``; per stage k < K, the rows of ``ProblemDef.g``
    that close the gap to stage k+1 (``gap[k]``, one per entry of ``x[k+1]``, in its order:
    row i involves ``x[k+1][i]`` with the coefficient ``gap_sign``, and nothing else of stage
    k+1)."""

    x: tuple[np.ndarray, ...]
    u: tuple[np.ndarray, ...]
    gap: tuple[np.ndarray, ...]
    gap_sign: float = -1.0


@dataclass(frozen=True)
class Stages:
    """The stage structure of a compiled NLP (module docstring): ``x[k]``, ``u[k]`` (indices
    into x), ``gap[k]`` (rows of the compiled g, k < K) and ``path[k]`` (every other row, each
    depending on the variables of stage k only), for k = 0..K; ``gap_sign`` as in StageSpec.
    Variables and rows ordered stage by stage: x[0], u[0], x[1], ... and gap[0], path[0],
    gap[1], ..., path[K]."""

    x: tuple[np.ndarray, ...]
    u: tuple[np.ndarray, ...]
    gap: tuple[np.ndarray, ...]
    path: tuple[np.ndarray, ...]
    gap_sign: float

    @property
    def count(self) -> int:
        return len(self.x)

    def var_order(self) -> np.ndarray:
        return np.concatenate([np.concatenate([xk, uk]) for xk, uk in
                               zip(self.x, self.u, strict=True)]).astype(np.int64)

    def row_order(self) -> np.ndarray:
        parts = []
        for k in range(self.count):
            if k < len(self.gap):
                parts.append(self.gap[k])
            parts.append(self.path[k])
        return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)

    def dims(self) -> dict[str, list[int]]:
        """nx, nu, ng per stage (Fatrop's manual structure)."""
        return {"nx": [int(v.size) for v in self.x], "nu": [int(v.size) for v in self.u],
                "ng": [int(v.size) for v in self.path]}


def derive_stages(spec: StageSpec, n: int, m: int, jac_rows: np.ndarray, jac_cols: np.ndarray,
                  hess_rows: np.ndarray, hess_cols: np.ndarray) -> tuple[Stages | None, str]:
    """The compiled NLP's :class:`Stages` from the problem's declaration and the Jacobian and
    Hessian patterns, or (None, reason)."""
    K = len(spec.x)
    if len(spec.u) != K or len(spec.gap) != K - 1:
        return None, "stage spec: x, u need K+1 entries and gap K"
    stage_of = np.full(n, -1, np.int64)
    is_state = np.zeros(n, bool)
    for k in range(K):
        for arr, st in ((spec.x[k], True), (spec.u[k], False)):
            if np.any(stage_of[arr] >= 0):
                return None, f"stage {k}: a variable belongs to two stages"
            stage_of[arr] = k
            is_state[arr] = st
    if np.any(stage_of < 0):
        return None, f"{int(np.sum(stage_of < 0))} variables belong to no stage"
    if np.any(stage_of[hess_rows] != stage_of[hess_cols]):
        return None, "the Hessian of the Lagrangian couples two stages"
    row_stage_min = np.full(m, np.iinfo(np.int64).max)
    row_stage_max = np.full(m, -1)
    np.minimum.at(row_stage_min, jac_rows, stage_of[jac_cols])
    np.maximum.at(row_stage_max, jac_rows, stage_of[jac_cols])
    is_gap = np.zeros(m, bool)
    gap_of = np.full(m, -1, np.int64)
    for k, rows in enumerate(spec.gap):
        gap_of[np.asarray(rows, np.int64)] = k
    order = np.argsort(gap_of[jac_rows], kind="stable")
    bounds = np.searchsorted(gap_of[jac_rows][order], np.arange(-1, K))
    for k, rows in enumerate(spec.gap):
        rows = np.asarray(rows, np.int64)
        if rows.size != spec.x[k + 1].size:
            return None, f"stage {k}: {rows.size} gap rows for {spec.x[k + 1].size} states"
        is_gap[rows] = True
        sel = order[bounds[k + 1]:bounds[k + 2]] if k + 2 < bounds.size else order[
            bounds[k + 1]:]
        r, c = jac_rows[sel], jac_cols[sel]
        nxt = stage_of[c] == k + 1
        if np.any((stage_of[c] != k) & ~nxt):
            return None, f"stage {k}: a gap row touches a stage other than {k} and {k + 1}"
        if np.any(nxt & ~is_state[c]):
            return None, f"stage {k}: a gap row touches a control of stage {k + 1}"
        pos_row = {int(v): i for i, v in enumerate(rows)}
        pos_col = {int(v): i for i, v in enumerate(spec.x[k + 1])}
        pairs = sorted((pos_row[int(a)], pos_col[int(b)]) for a, b in zip(r[nxt], c[nxt],
                                                                          strict=True))
        if pairs != [(i, i) for i in range(rows.size)]:
            return None, f"stage {k}: the gap rows are not x_{k + 1} entry by entry"
    path: list[list[int]] = [[] for _ in range(K)]
    for r in np.flatnonzero(~is_gap):
        lo, hi = int(row_stage_min[r]), int(row_stage_max[r])
        if hi < 0:
            lo = hi = 0  # a row without variables (constant): the first stage
        if lo != hi:
            return None, f"row {int(r)} couples stages {lo} and {hi}"
        path[lo].append(int(r))
    return Stages(x=tuple(np.asarray(v, np.int64) for v in spec.x),
                  u=tuple(np.asarray(v, np.int64) for v in spec.u),
                  gap=tuple(np.asarray(v, np.int64) for v in spec.gap),
                  path=tuple(np.asarray(p, np.int64) for p in path),
                  gap_sign=float(spec.gap_sign)), ""
