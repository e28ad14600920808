"""The report's two success measures, ``solved`` and ``best`` (docs/report.md, docs/results.md).

- **solved** is the store's column: a verified local solution (robobench's KKT check passed,
  second order not ``fail``). It says nothing about *which* local solution: SLSQP ending at
  f = 129.5 on hs071 (best known 17.01) is solved.
- **best** adds the objective: a solved run whose ``f`` is at most ``f_ref + BEST_RTOL *
  max(1, |f_ref|)``. ``f_ref`` is the problem's best known value (the store's ``f_best``) when
  it has one, otherwise the lowest ``f`` among the solved runs of every solver of the study
  on the same NLP (problem, formulation, disturbance and, for a disturbed cost, the seed that
  drew its direction; any start), which is what the Moré-Wild data profile's ``f_L`` is
  too. A run below a known value by more than the tolerance is also *best* (the known value
  was beaten, and the run is verified).
- A problem whose best known value is an **unattained infimum** (tag ``unattained-infimum``,
  e.g. mpcc-dempe: f -> 28.25 only as a multiplier runs to infinity) has no local solution
  that attains it, so ``solved`` cannot be the gate: a run there is *best* when it is
  primal feasible (``inf_pr_scaled`` and ``mpcc_residual`` <= FEAS_TOL) and within the
  tolerance of the infimum, verified or not. The report flags such problems by name.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: relative tolerance of ``best``: |f - f_ref| within 1e-4 * max(1, |f_ref|)
BEST_RTOL = 1e-4
#: primal feasibility a run on an unattained-infimum problem needs to count as best
FEAS_TOL = 1e-6
#: the problem tag of a best known value that no feasible point attains
UNATTAINED_TAG = "unattained-infimum"
#: the columns the reference is taken over (the NLP, whatever the start); the seed joins them
#: when the cost is disturbed, since it draws the disturbance's direction (docs/results.md)
NLP_COLS: tuple[str, ...] = ("study", "problem", "formulation", "disturbance")

MEASURES: dict[str, str] = {
    "solved": "solved (a verified local solution: KKT check passed, second order not failing)",
    "best": f"best (solved and f within {BEST_RTOL:g} relative of the best known value, or of "
            f"the study's best solved f where none is known)",
}


def unattained_problems(names: pd.Series) -> set[str]:
    """The problem names (of ``names``) whose best known value is an unattained infimum."""
    from robobench.problems.registry import problem_tags

    return {n for n in names.unique() if UNATTAINED_TAG in problem_tags(str(n))}


def add_best(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``f_ref`` (the reference value), ``f_ref_source`` ('known', 'study', 'infimum' or
    '' when nothing is known and nothing solved) and ``best`` to a normalised runs frame."""
    df = df.copy()
    if df.empty:
        df["f_ref"], df["f_ref_source"], df["best"] = np.nan, "", False
        return df
    f = pd.to_numeric(df["f"], errors="coerce").astype(float)
    known = pd.to_numeric(df["f_best"], errors="coerce").astype(float)
    solved = df["solved"].astype(bool) & np.isfinite(f)
    dist = pd.to_numeric(df["disturbance"], errors="coerce").fillna(0.0)
    keys = [df[c] for c in NLP_COLS] + [df["seed"].where(dist != 0, -1)]
    study_best = f.where(solved).groupby(keys).transform("min")
    inf = df["problem_name"].isin(unattained_problems(df["problem_name"]))
    ref = known.where(np.isfinite(known), study_best)
    df["f_ref"] = ref
    df["f_ref_source"] = np.where(np.isfinite(known), np.where(inf, "infimum", "known"),
                                  np.where(np.isfinite(study_best), "study", ""))
    close = np.isfinite(f) & np.isfinite(ref) & (
        f <= ref + BEST_RTOL * np.maximum(1.0, ref.abs()))
    pr = pd.to_numeric(df.get("inf_pr_scaled", pd.Series(np.nan, index=df.index)),
                       errors="coerce").astype(float)
    res = pd.to_numeric(df.get("mpcc_residual", pd.Series(np.nan, index=df.index)),
                        errors="coerce").astype(float)
    feasible = (pr <= FEAS_TOL) & ~(res > FEAS_TOL)
    df["best"] = np.where(inf, close & feasible, close & solved).astype(bool)
    return df
