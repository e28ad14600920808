"""The stage structure of a collocation NLP (``ProblemDef.stages``, checked by the NLP into
``nlp.stages``, see robobench/nlp_stages.py).

Stage k is interval k: its state is the value and rate at the grid point t_k, which in the
standard basis are the variables a_k, b_k; its other variables ("controls" to an OCP solver)
are c_k, d_k, the two control values and the point variables of its points (the final grid
point's with the last interval). The gap-closing rows are the continuity rows
``q_k(h) - a_{k+1} = 0`` and ``q̇_k(h) - b_{k+1} = 0`` (coefficient -1 on the next state).
A Lagrange basis has no variable that is q̇(t_k), and boundary constraints couple the first and
last stages: such problems get no stages (None).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from robobench.nlp_stages import StageSpec


def stage_spec(poly: str, state_idx: np.ndarray, u_idx: np.ndarray, w_of_interval: Sequence[Any],
               gap_rows: Sequence[np.ndarray], has_boundary: bool) -> StageSpec | None:
    """The StageSpec of a transcription (module docstring), or None where it has none.

    ``w_of_interval[k]``: the point-variable indices of interval k's points; ``gap_rows[k]``:
    the 2 nq continuity rows from interval k to k+1 (q rows, then q̇ rows)."""
    if poly != "standard" or has_boundary:
        return None
    N = state_idx.shape[0]
    xs = tuple(state_idx[k, 0:2, :].reshape(-1) for k in range(N))
    us = tuple(np.concatenate([state_idx[k, 2:4, :].reshape(-1), u_idx[k].reshape(-1),
                               np.asarray(w_of_interval[k], np.int64).reshape(-1)])
               for k in range(N))
    return StageSpec(x=xs, u=us, gap=tuple(np.asarray(r, np.int64) for r in gap_rows),
                     gap_sign=-1.0)


def w_by_interval(pts: Sequence[tuple[int, float, str, int]], w_idx: Sequence[np.ndarray],
                  N: int) -> list[np.ndarray]:
    """The point variables of each interval's points (the final grid point with the last)."""
    out: list[list[np.ndarray]] = [[] for _ in range(N)]
    for (k, _, _, _), w in zip(pts, w_idx, strict=True):
        out[k].append(np.asarray(w, np.int64))
    return [np.concatenate(v) if v else np.zeros(0, np.int64) for v in out]
