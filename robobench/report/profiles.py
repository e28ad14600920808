"""Dolan-Moré performance profiles and Moré-Wild data profiles: pure functions on frames.

Vocabulary (used by every report section, so that a table and a profile count the same things):

- an **instance** is one NLP from one start: ``INSTANCE_COLS`` = (problem, formulation, start,
  seed, disturbance). The formulation is part of it because two transcriptions of one MPCC are
  two different NLPs; for every non-MPCC problem it is constant, so the instance is the
  (problem, start, seed, disturbance) of the study.
- a **config** is a solver with the options that vary in the store (:func:`config_labels`):
  ``al[inner=tron]`` and ``al[inner=lbfgsb]`` are two competitors, ``ipopt`` is one.
- **solved** is the store's ``solved`` column and nothing else (a verified local solution:
  robobench's own KKT check, second order not failing), never the solver's own status; **best**
  (report/success.py) adds the objective. Profiles take either (``success=``).
- a pair (instance, config) that was never run is not a failure: a profile is drawn on the
  instances every plotted config ran (:func:`common_instances`), and a gradient axis only
  holds configs whose runs carry real counts (:func:`configs_with_counts`).

Performance profile (Dolan & Moré 2002). For a metric ``t`` (wall time, gradient evaluations)
``t[p, s]`` is the metric of config ``s`` on instance ``p`` when solved, else +inf (also when the
pair was never run). The ratio is ``r[p, s] = t[p, s] / min_s t[p, s]`` (+inf when nobody solved
``p``) and ``rho_s(tau) = |{p : r[p, s] <= tau}| / |P|``. Metric values are floored
(``METRIC_FLOOR``) so that a run that needed no gradient or no measurable time does not divide
by zero.

Data profile (Moré & Wild 2009), on gradient evaluations, with tolerance ``tau`` (1e-3):
``f_L`` is the reference of the ``best`` measure (report/success.py: the problem's best known
value, else the lowest ``f`` of the study's solved runs on that NLP), or, for frames without
it, the best ``f`` among solved runs of the instance; ``f0`` its starting objective (the
median over the instance's runs of the first trace row's ``f``: every solver logs its start
point, IPOPT after pushing it into the bounds' interior, hence the median). The convergence
threshold is ``f_L + tau * scale`` with ``scale = |f0 - f_L|`` (or ``max(1, |f_L|)`` when ``f0``
is unknown or not above ``f_L``, which happens on constrained problems started infeasibly).
``t[p, s]`` is the cumulative ``n_grad`` at the first trace row of a *solved* run whose ``f`` is
at most the threshold and whose ``inf_pr`` is at most ``feas_tol`` (an infeasible iterate with a
low objective has not solved anything). When no trace row qualifies but the run's verified
final point meets the threshold, ``t`` is the run's total ``n_grad``; otherwise +inf.
``d_s(k) = |{p : t[p, s] <= k}| / |P|``. The budget ``k`` is in gradient evaluations, not in
Moré-Wild's simplex gradients ``k / (n_p + 1)``: that normalisation prices a finite-difference
gradient, and every solver here gets exact ones.

Duplicate runs of one (instance, config), e.g. the same run stored by two studies, are reduced
to the most recently created one (:func:`dedupe`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable

import numpy as np
import pandas as pd

INSTANCE_COLS: tuple[str, ...] = ("problem", "formulation", "start", "seed", "disturbance")

#: smallest value a metric takes in a ratio (seconds / gradient evaluations)
METRIC_FLOOR: dict[str, float] = {"wall_time": 1e-6, "cpu_time": 1e-6, "n_grad": 1.0}

#: the shifts of the shifted geometric means (10 ms, 10 gradient evaluations)
SHIFTS: dict[str, float] = {"wall_time": 0.01, "cpu_time": 0.01, "n_grad": 10.0}


# ---------------------------------------------------------------------------- frame vocabulary
def parse_options(raw: object) -> dict[str, str]:
    """A run's ``solver_options`` JSON as a flat str -> str dict (empty for ''/None/'{}').

    Values become strings so that labels and group keys never depend on int/float spelling
    differences between two writers; an unparsable blob is kept whole under ``options``.
    """
    if raw is None or (isinstance(raw, float) and math.isnan(raw)):
        return {}
    text = str(raw).strip()
    if not text or text in ("{}", "null"):
        return {}
    try:
        obj = json.loads(text)
    except ValueError:
        return {"options": text}
    if not isinstance(obj, dict):
        return {"options": text}
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in obj.items()}


def config_labels(runs: pd.DataFrame) -> pd.Series:
    """One label per run: the solver name plus the options that vary among that solver's runs.

    Showing only varying options keeps labels short (``al[inner=tron]``, not every default) and
    makes one label mean one competitor across the whole report.
    """
    opts = [parse_options(v) for v in runs.get("solver_options", pd.Series([""] * len(runs)))]
    solvers = runs["solver"].fillna("").astype(str).tolist()
    varying: dict[str, list[str]] = {}
    for s in set(solvers):
        dicts = [o for o, name in zip(opts, solvers, strict=True) if name == s]
        keys = sorted({k for o in dicts for k in o})
        varying[s] = [k for k in keys if len({o.get(k, "\0") for o in dicts}) > 1]
    labels = []
    for o, s in zip(opts, solvers, strict=True):
        parts = [f"{k}={o[k]}" for k in varying[s] if k in o]
        labels.append(f"{s}[{','.join(parts)}]" if parts else s)
    return pd.Series(labels, index=runs.index, name="config", dtype=object)


def normalize_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """A copy with the columns the report relies on filled and typed, plus derived columns.

    Adds ``config`` (:func:`config_labels`), the ``inner``/``warm`` options ('' if absent) and
    the second success measure ``best`` with its reference ``f_ref`` (report/success.py).
    Missing keys are filled (seed -1, disturbance 0, formulation '') so that group-bys never drop
    rows with nulls, and ``solved``/``verified`` missing means False.
    """
    df = runs.copy()
    defaults: dict[str, object] = {
        "study": "adhoc", "problem": "", "problem_name": "", "family": "", "robot": "",
        "formulation": "", "solver": "", "solver_options": "", "start": "", "warm_from": "",
        "status": "", "env_id": "", "created": "", "contact_mode": "",
    }
    for col, val in defaults.items():
        if col not in df:
            df[col] = val
        df[col] = df[col].astype(object).where(df[col].notna(), val).astype(str)
    for col in ("solved", "verified"):
        if col not in df:
            df[col] = False
        df[col] = df[col].astype(object).where(df[col].notna(), False).astype(bool)
    df["seed"] = pd.to_numeric(df.get("seed"), errors="coerce").fillna(-1).astype(np.int64)
    df["disturbance"] = pd.to_numeric(df.get("disturbance"), errors="coerce").fillna(0.0)
    for col in ("n_grad", "wall_time", "cpu_time", "f", "f_best", "obj_gap", "mpcc_residual",
                "inf_pr_scaled", "iterations", "n_comp", "trace_rows"):
        df[col] = (pd.to_numeric(df[col], errors="coerce") if col in df
                   else pd.Series(np.nan, index=df.index)).astype(float)
    df["config"] = config_labels(df)
    opts = [parse_options(v) for v in df["solver_options"]]
    df["inner"] = [o.get("inner", "") for o in opts]
    df["warm"] = [o.get("warm", "") for o in opts]
    from robobench.report.success import add_best

    return add_best(df)


def dedupe(runs: pd.DataFrame, config_col: str = "config") -> pd.DataFrame:
    """One run per (instance, config): the most recently created (see the module docstring)."""
    if runs.empty:
        return runs
    keys = [*INSTANCE_COLS, config_col]
    order = runs.sort_values(["created", "run_key"] if "run_key" in runs else ["created"])
    return order.drop_duplicates(keys, keep="last").sort_index()


def shifted_geomean(values: Iterable[float], shift: float) -> float:
    """``exp(mean(log(v + shift))) - shift``; nan for no values.

    The shift keeps a few near-zero times from dominating a geometric mean, the way MIP and NLP
    benchmarks (Mittelmann, Achterberg) report them.
    """
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return float("nan")
    return float(np.exp(np.mean(np.log(np.maximum(v, 0.0) + shift))) - shift)


# ---------------------------------------------------------------------------- Dolan-Moré
def metric_matrix(runs: pd.DataFrame, metric: str, config_col: str = "config",
                  configs: list[str] | None = None, success: str = "solved") -> pd.DataFrame:
    """Instances x configs of ``metric`` for successful runs (``success``: the column
    ``solved`` or ``best``), +inf for unsuccessful or missing pairs.

    Rows are every instance some config attempted; a missing pair is +inf here, so a profile
    must first restrict its runs to the instances every plotted config ran
    (:func:`common_instances`): a pair never run is not a failure.
    """
    floor = METRIC_FLOOR.get(metric, 0.0)
    df = dedupe(runs, config_col)
    cols = configs if configs is not None else sorted(df[config_col].unique())
    if df.empty:
        return pd.DataFrame(columns=cols, dtype=float)
    val = pd.to_numeric(df[metric], errors="coerce").astype(float)
    val = val.where(df[success].astype(bool) & np.isfinite(val), np.inf)
    val = np.maximum(val, floor)
    t = df.assign(_v=val).pivot_table(index=list(INSTANCE_COLS), columns=config_col,
                                      values="_v", aggfunc="min")
    t = t.reindex(columns=cols).fillna(np.inf).astype(float)
    t.columns.name = None
    return t


def common_instances(runs: pd.DataFrame, configs: list[str], config_col: str = "config"
                     ) -> tuple[pd.DataFrame, int]:
    """The runs of ``configs`` on the instances every one of them ran, and how many instances
    some of them ran but not all (left out: a pair never run is not a failure)."""
    df = runs[runs[config_col].isin(configs)]
    if df.empty or not configs:
        return df, 0
    inst = list(INSTANCE_COLS)
    per = df.groupby(inst, observed=True)[config_col].nunique()
    keep = per[per == len(set(configs))].index
    mask = pd.MultiIndex.from_frame(df[inst]).isin(keep)
    return df[mask], int(len(per) - len(keep))


def trace_has_counts(trace: pd.DataFrame, col: str = "n_grad") -> bool:
    """Whether a run's trace rows carry real per-iteration counts (CasADi plugins log NaN)."""
    if trace.empty or col not in trace:
        return False
    return bool(np.isfinite(pd.to_numeric(trace[col], errors="coerce").to_numpy(float)).any())


def configs_with_counts(runs: pd.DataFrame, traces: pd.DataFrame | None = None,
                        configs: list[str] | None = None, config_col: str = "config"
                        ) -> list[str]:
    """The configs whose every solved run has a finite ``n_grad`` and, when ``traces`` is
    given, whose every solved run with trace rows has real gradient counts in them (unsolved
    runs add no value to a profile, and a killed run may have no counters at all).

    Only these belong on a gradient-evaluation axis; turning NaN into 0 or 1 would draw a
    solver that "solves 67% of instances within one gradient evaluation".
    """
    cols = configs if configs is not None else sorted(runs[config_col].unique())
    ok = []
    with_counts: set[str] = set()
    if traces is not None and not traces.empty:
        ng = pd.to_numeric(traces["n_grad"], errors="coerce")
        with_counts = set(traces.loc[np.isfinite(ng), "run_key"])
    for c in cols:
        g = runs[(runs[config_col] == c) & runs["solved"].astype(bool)]
        if not np.isfinite(pd.to_numeric(g["n_grad"], errors="coerce")).all():
            continue
        if traces is not None:
            traced = g.loc[g["trace_rows"].fillna(0) > 0, "run_key"]
            if not set(traced) <= with_counts:
                continue
        ok.append(c)
    return ok


def performance_ratios(t: pd.DataFrame) -> pd.DataFrame:
    """``t / min over configs`` per instance; +inf where the config failed or nobody solved."""
    best = t.min(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = t.div(best, axis=0)
    return r.where(np.isfinite(t), np.inf)


def profile_fraction(values: pd.DataFrame, at: float) -> pd.Series:
    """Fraction of instances (rows) whose value is <= ``at``, per config (column)."""
    n = len(values)
    if n == 0:
        return pd.Series(0.0, index=values.columns)
    return (values <= at).sum(axis=0) / n


def step_profile(values: pd.DataFrame, x_name: str, y_name: str) -> pd.DataFrame:
    """The exact step curves of a profile: for each config, the value after each breakpoint.

    Long format (config, x, y) with one row per distinct finite value plus a final row at
    x = +inf holding the fraction the config ever reaches; that is what the CSV exports and
    what the figures draw (``where='post'``).
    """
    rows = []
    n = len(values)
    for c in values.columns:
        v = np.sort(values[c].to_numpy(float))
        fin = v[np.isfinite(v)]
        for x in np.unique(fin):
            rows.append((c, float(x), float(np.searchsorted(v, x, side="right")) / n))
        rows.append((c, math.inf, fin.size / n if n else 0.0))
    return pd.DataFrame(rows, columns=["config", x_name, y_name])


def performance_profile(t: pd.DataFrame) -> pd.DataFrame:
    """Dolan-Moré curves of a metric matrix: columns config, tau, log2_tau, rho."""
    prof = step_profile(performance_ratios(t), "tau", "rho")
    with np.errstate(divide="ignore"):
        prof.insert(2, "log2_tau", np.log2(prof["tau"].to_numpy(float)))
    return prof


# ---------------------------------------------------------------------------- Moré-Wild
def _first_f(traces: pd.DataFrame) -> pd.Series:
    """The first trace row's f per run_key (the objective at the solver's start point)."""
    if traces.empty:
        return pd.Series(dtype=float)
    tr = traces.sort_values(["run_key", "row"])
    return tr.groupby("run_key")["f"].first().astype(float)


def _trace_arrays(traces: pd.DataFrame, budget: str
                  ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per run_key with real ``budget`` counts: (f, inf_pr, cumulative count) arrays in row
    order. A row without a count carries the previous one (cumulative by contract); rows
    before the first count are -inf, so they never qualify. One sort and one pass over the
    whole frame instead of a group-by per run (the thesis store has 160 000 trace rows)."""
    if traces.empty:
        return {}
    tr = traces.sort_values(["run_key", "row"], kind="stable")
    keys = tr["run_key"].to_numpy(object)
    f = pd.to_numeric(tr["f"], errors="coerce").to_numpy(float)
    pr = pd.to_numeric(tr["inf_pr"], errors="coerce").to_numpy(float)
    cnt = pd.to_numeric(tr[budget], errors="coerce").to_numpy(float)
    bounds = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    out = {}
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(keys)], strict=True):
        c = cnt[lo:hi]
        fin = np.isfinite(c)
        if not fin.any():
            continue  # no count of this kind: judged on the run's total
        out[str(keys[lo])] = (f[lo:hi], pr[lo:hi],
                              np.fmax.accumulate(np.where(fin, c, -np.inf)))
    return out


def data_profile_times(runs: pd.DataFrame, traces: pd.DataFrame, tau: float = 1e-3,
                       feas_tol: float = 1e-6, config_col: str = "config",
                       configs: list[str] | None = None, budget: str = "n_grad",
                       success: str = "solved") -> pd.DataFrame:
    """Instances x configs: gradient evaluations (``budget="n_grad"``) or iterations
    (``budget="iteration"``) each run needed to pass the Moré-Wild test.

    Exact definition in the module docstring. ``traces`` holds the TRACES_SCHEMA rows of (at
    least) the given runs; runs without a trace are judged on their final point only, and so
    are runs whose trace has no count of that kind (all NaN: the run's total is the budget,
    never a guessed 0 or 1). Only successful runs (``success``) qualify.
    """
    total_col = "n_grad" if budget == "n_grad" else "iterations"
    df = dedupe(runs, config_col)
    cols = configs if configs is not None else sorted(df[config_col].unique())
    if df.empty:
        return pd.DataFrame(columns=cols, dtype=float)
    df = df.copy()
    inst = list(INSTANCE_COLS)
    f = pd.to_numeric(df["f"], errors="coerce").astype(float)
    solved = df[success].astype(bool) & np.isfinite(f)
    df["_fs"] = f.where(df["solved"].astype(bool) & np.isfinite(f), np.nan)
    f_l = df.groupby(inst)["_fs"].transform("min")
    if "f_ref" in df:  # the `best` measure's reference: the known value, else the study's best
        ref = pd.to_numeric(df["f_ref"], errors="coerce").astype(float)
        f_l = ref.where(np.isfinite(ref), f_l)
    f0_run = df["run_key"].map(_first_f(traces)).astype(float)
    f0 = f0_run.groupby([df[c] for c in inst]).transform("median")
    scale = (f0 - f_l).abs()
    bad = ~np.isfinite(scale) | ~(f0 > f_l)
    scale = scale.where(~bad, np.maximum(1.0, f_l.abs()))
    df["_thr"] = f_l + tau * scale

    spans = _trace_arrays(traces[traces["run_key"].isin(set(df["run_key"][solved]))]
                          if not traces.empty else traces, budget)
    out = np.full(len(df), np.inf)
    totals = pd.to_numeric(df[total_col], errors="coerce").astype(float)
    for i, (key, ok, thr, fin, ng) in enumerate(zip(df["run_key"], solved, df["_thr"], f,
                                                    totals, strict=True)):
        if not ok or not np.isfinite(thr):
            continue
        arrays = spans.get(key)
        if arrays is not None:
            tf, tp, tg = arrays
            hit = np.flatnonzero((tf <= thr) & (tp <= feas_tol) & np.isfinite(tg))
            if hit.size:
                out[i] = max(tg[hit[0]], METRIC_FLOOR["n_grad"])
                continue
        if fin <= thr and np.isfinite(ng):
            out[i] = max(float(ng), METRIC_FLOOR["n_grad"])
    df["_t"] = out
    t = df.pivot_table(index=inst, columns=config_col, values="_t", aggfunc="min")
    t = t.reindex(columns=cols).fillna(np.inf).astype(float)
    t.columns.name = None
    return t


def data_profile(t: pd.DataFrame) -> pd.DataFrame:
    """Moré-Wild curves of a budget matrix: columns config, budget, d."""
    return step_profile(t, "budget", "d")
