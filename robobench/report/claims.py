"""The study's claims C1-C7, each with a verdict computed from the stored runs by a stated rule.

Every verdict is a rule over the store (stated next to it in the report), with uncertainty:

- success rates carry Wilson 95 % intervals (``scipy.stats.binomtest(...).proportion_ci``),
  medians bootstrap 95 % intervals (``scipy.stats.bootstrap``, percentile, fixed seed);
- one config is **better** than another only when the intervals separate: its success rate's
  interval lies above the other's, or the rates' intervals overlap and its median cost's
  interval lies below the other's. Overlapping intervals are a **tie**, and a tie never
  reproduces a claim that one solver is better;
- a comparison is **insufficient data** when a config it needs was not run, or has fewer than
  :data:`MIN_RUNS` runs (:data:`MIN_SOLVED` solved runs for a comparison of medians);
- a claim's verdict over its groups (problems, problem groups): *reproduced* when it holds in
  every group with data, *refuted* when it fails (the opposite is shown) in every one, *tie*
  when no group shows a difference either way, *mixed* otherwise, *insufficient data* when no
  group has enough, *no data* when the suite behind it was not run.

Success is ``solved`` (a verified local solution, docs/report.md); costs are medians over
solved runs. The Measured column is prose with numbers. Each claim has one implementation here;
report sections that show a claim's table (validation.py for C7) call it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from robobench.problems.registry import problem_tags

#: the family of the chapter-3 inverse-geometry problems (claims C1-C5)
IG_FAMILY = "ig"
#: relative agreement of the objective claimed by the study (claim C7)
AGREE_RTOL = 1e-6
#: fewer runs than this per config in a comparison: insufficient data
MIN_RUNS = 20
#: fewer solved runs than this: a median is not compared (insufficient data)
MIN_SOLVED = 10
#: confidence level of every interval
LEVEL = 0.95
#: bootstrap resamples (percentile intervals, seed 0: a report is reproducible)
N_BOOT = 2000
#: C3: IPOPT "does not benefit" when its warm median n_grad is above this share of the cold one
C3_SHARE = 0.5

IPOPTS = ("ipopt", "casadi-ipopt")


@dataclass
class Verdict:
    claim: str
    rule: str
    verdict: str
    evidence: str
    command: str


# ---------------------------------------------------------------------------- statistics
def wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson score interval of a success rate k/n at LEVEL; (nan, nan) for n = 0."""
    from scipy.stats import binomtest

    if n <= 0:
        return math.nan, math.nan
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=LEVEL, method="wilson")
    return float(ci.low), float(ci.high)


def median_ci(values: Iterable[float]) -> tuple[float, float, float]:
    """(median, low, high): bootstrap percentile interval at LEVEL; nan bounds under 2 values."""
    from scipy.stats import bootstrap

    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    med = float(np.median(v))
    if v.size < 2 or np.all(v == v[0]):
        return med, med, med
    res = bootstrap((v,), np.median, confidence_level=LEVEL, n_resamples=N_BOOT,
                    method="percentile", random_state=0, vectorized=True, axis=-1)
    return med, float(res.confidence_interval.low), float(res.confidence_interval.high)


def ratio_ci(num: np.ndarray, den: np.ndarray) -> tuple[float, float, float]:
    """(median(num)/median(den), low, high): bootstrap of the ratio of two medians."""
    from scipy.stats import bootstrap

    num = np.asarray(num, float)
    den = np.asarray(den, float)
    if num.size == 0 or den.size == 0 or np.median(den) <= 0:
        return math.nan, math.nan, math.nan
    r = float(np.median(num) / np.median(den))
    if num.size < 2 or den.size < 2:
        return r, math.nan, math.nan
    res = bootstrap((num, den), lambda a, b, axis=-1: np.median(a, axis=axis)
                    / np.maximum(np.median(b, axis=axis), 1e-300),
                    confidence_level=LEVEL, n_resamples=N_BOOT, method="percentile",
                    random_state=0, vectorized=True, axis=-1)
    return r, float(res.confidence_interval.low), float(res.confidence_interval.high)


@dataclass
class Stats:
    """One config's numbers in one group."""

    name: str
    n: int
    k: int
    rate_lo: float
    rate_hi: float
    cost: float
    cost_lo: float
    cost_hi: float
    cost_col: str

    def text(self) -> str:
        unit = " s" if self.cost_col == "wall_time" else ""
        cost = ("no solved run" if not np.isfinite(self.cost) else
                f"median {_cost_name(self.cost_col)} {_num(self.cost)}{unit} "
                f"[{_num(self.cost_lo)}, {_num(self.cost_hi)}]")
        if self.n == 0:
            return f"{self.name}: not run"
        return (f"{self.name}: {self.k}/{self.n} solved "
                f"[{self.rate_lo:.2f}, {self.rate_hi:.2f}], {cost}")


def _cost_name(col: str) -> str:
    return {"n_grad": "n_grad", "wall_time": "time"}.get(col, col)


def _num(v: float) -> str:
    return "nan" if not np.isfinite(v) else f"{v:.3g}"


def stats(g: pd.DataFrame, name: str, cost_col: str = "n_grad") -> Stats:
    n, k = len(g), int(g["solved"].sum())
    lo, hi = wilson(k, n)
    ok = pd.to_numeric(g.loc[g["solved"].astype(bool), cost_col], errors="coerce")
    med, clo, chi = median_ci(ok.to_numpy(float))
    return Stats(name, n, k, lo, hi, med, clo, chi, cost_col)


def compare(a: Stats, b: Stats, by: str = "rate-then-cost") -> str:
    """'better', 'worse', 'tie' or 'insufficient' for a against b.

    ``by``: 'rate-then-cost' (success rate first, the median cost when the rates tie),
    'rate' (success rate only) or 'cost' (median cost over solved runs only).
    """
    if a.n < MIN_RUNS or b.n < MIN_RUNS:
        return "insufficient"
    if by in ("rate", "rate-then-cost"):
        if a.rate_lo > b.rate_hi:
            return "better"
        if b.rate_lo > a.rate_hi:
            return "worse"
        if by == "rate":
            return "tie"
    if a.k < MIN_SOLVED or b.k < MIN_SOLVED:
        return "tie" if by == "rate-then-cost" and a.k == b.k == 0 else "insufficient"
    if a.cost_hi < b.cost_lo:
        return "better"
    if b.cost_hi < a.cost_lo:
        return "worse"
    return "tie"


def combine(outcomes: list[str]) -> str:
    """A claim's verdict from its groups' outcomes ('reproduced', 'refuted', 'tie',
    'insufficient')."""
    if not outcomes:
        return "no data"
    known = [o for o in outcomes if o != "insufficient"]
    if not known:
        return "insufficient data"
    if all(o == "reproduced" for o in known):
        return "reproduced"
    if all(o == "refuted" for o in known):
        return "refuted"
    if all(o == "tie" for o in known):
        return "tie"
    return "mixed"


def one_vs_rest(stats_by: dict[str, Stats], mine: Iterable[str], by: str) -> tuple[str, str]:
    """Does the best of ``mine`` beat every other config? (group outcome, prose)."""
    mine = [m for m in mine if m in stats_by]
    others = [o for o in stats_by if o not in mine]
    if not mine:
        return "insufficient", "the claimed config was not run"
    if not others:
        return "insufficient", "no other config to compare with"
    best = max(mine, key=lambda m: (stats_by[m].rate_lo if by != "cost" else 0.0,
                                    -stats_by[m].cost if np.isfinite(stats_by[m].cost)
                                    else -math.inf))
    res = {o: compare(stats_by[best], stats_by[o], by) for o in others}
    words = "; ".join(f"{best} vs {o}: {r}" for o, r in sorted(res.items()))
    vals = set(res.values())
    if vals == {"better"}:
        out = "reproduced"
    elif "worse" in vals:
        out = "refuted"
    elif "insufficient" in vals:
        out = "insufficient"
    else:
        out = "tie"
    return out, words


def _group_text(label: str, outcome: str, st: dict[str, Stats], words: str) -> str:
    return (f"{label} → {outcome}: " + "; ".join(s.text() for s in st.values())
            + (f" ({words})" if words else ""))


def _tagged(df: pd.DataFrame, tag: str) -> pd.Series:
    """Rows whose problem carries ``tag`` (problems.registry.PROBLEM_TAGS)."""
    names = {n for n in df["problem_name"].unique() if tag in problem_tags(n)}
    return df["problem_name"].isin(names)


def _ig(df: pd.DataFrame) -> pd.Series:
    return df["family"] == IG_FAMILY


def _ranking_claim(d: pd.DataFrame, key: str, mine: Callable[[str], bool], by: str,
                   cost_col: str) -> tuple[str, str]:
    """Per problem: does a config of ``mine`` beat every other? (verdict, measured prose)."""
    outcomes, parts = [], []
    for prob, gp in d.groupby("problem_name", sort=True):
        st = {str(c): stats(g, str(c), cost_col) for c, g in gp.groupby(key, sort=True)}
        out, words = one_vs_rest(st, [c for c in st if mine(c)], by)
        outcomes.append(out)
        parts.append(_group_text(str(prob), out, st, words))
    return combine(outcomes), ". ".join(parts)


_RULE_BETTER = (f"better = Wilson {LEVEL:.0%} intervals of the success rates separate, or they "
                f"overlap and the bootstrap {LEVEL:.0%} intervals of the median cost separate; "
                f"overlap = tie (not reproduced); < {MIN_RUNS} runs (or < {MIN_SOLVED} solved "
                f"for a median) per config = insufficient data")


# ---------------------------------------------------------------------------- the claims
def c1(df: pd.DataFrame) -> Verdict:
    d = df[(df["start"] == "random") & _ig(df)]
    verdict, ev = _ranking_claim(d, "solver", lambda s: s in IPOPTS, "rate-then-cost",
                                 "n_grad")
    return Verdict("C1: IPOPT is the best solver from random starts (IG problems).",
                   f"per IG problem, an IPOPT adapter is better than every other solver "
                   f"(success rate, then median n_grad); {_RULE_BETTER}",
                   verdict, ev, "robobench suite ch3-random && robobench report")


def c2(df: pd.DataFrame) -> Verdict:
    d = df[(df["start"] == "warm") & _ig(df) & (df["study"] != "ch3-inner")
           & (df["study"] != "ch3-warm-strategy")]
    verdict, ev = _ranking_claim(d, "config", lambda c: c.startswith("slsqp"), "cost",
                                 "n_grad")
    return Verdict("C2: SLSQP is the most efficient solver when warm started.",
                   f"per IG problem, SLSQP's median n_grad over solved warm-started runs (all "
                   f"disturbances) is below every other config's, bootstrap {LEVEL:.0%} "
                   f"intervals separated; overlap = tie; < {MIN_RUNS} runs or < {MIN_SOLVED} "
                   f"solved per config = insufficient data",
                   verdict, ev, "robobench suite ch3-warmstart && robobench report")


def c3(df: pd.DataFrame) -> Verdict:
    outcomes, parts = [], []
    for prob in sorted(df.loc[_ig(df), "problem_name"].unique()):
        cold = df[(df["start"] == "random") & (df["problem_name"] == prob)
                  & (df["solver"] == "ipopt")]
        for warm in ("primal", "primal-dual"):
            w = df[(df["start"] == "warm") & (df["problem_name"] == prob)
                   & (df["solver"] == "ipopt") & (df["warm"] == warm)]
            if cold.empty and w.empty:
                continue
            cs, ws = cold[cold["solved"]], w[w["solved"]]
            r, lo, hi = ratio_ci(ws["n_grad"].to_numpy(float), cs["n_grad"].to_numpy(float))
            if len(cs) < MIN_SOLVED or len(ws) < MIN_SOLVED:
                out = "insufficient"
            elif lo > C3_SHARE:
                out = "reproduced"
            elif hi < C3_SHARE:
                out = "refuted"
            else:
                out = "tie"
            if warm == "primal":
                outcomes.append(out)
            parts.append(f"{prob} ipopt[{warm}] → {out if warm == 'primal' else 'shown'}: "
                         f"warm/cold median n_grad = {_num(r)} [{_num(lo)}, {_num(hi)}] over "
                         f"{len(ws)}/{len(w)} and {len(cs)}/{len(cold)} solved runs")
    return Verdict("C3: IPOPT does not benefit from warm starts.",
                   f"per IG problem, the bootstrap {LEVEL:.0%} interval of IPOPT's primal-warm "
                   f"/ random-start median n_grad ratio lies above {C3_SHARE:g} (refuted below "
                   f"it, tie when it straddles it; primal-dual shown beside); < {MIN_SOLVED} "
                   f"solved runs on either side = insufficient data",
                   combine(outcomes), ". ".join(parts),
                   "robobench suite ch3-random && robobench suite ch3-warmstart")


def c4(df: pd.DataFrame) -> Verdict:
    d = df[(df["solver"] == "al") & (df["study"] == "ch3-inner")]
    verdict, ev = _ranking_claim(d, "inner", lambda c: c == "tron", "rate-then-cost",
                                 "wall_time")
    return Verdict("C4: TRON is the best inner solver of the augmented Lagrangian.",
                   f"per IG problem of the warm-start grid, tron is better than every other "
                   f"inner solver (success rate, then median wall time); {_RULE_BETTER}",
                   verdict, ev, "robobench suite ch3-inner && robobench report")


def c5(df: pd.DataFrame) -> Verdict:
    d = df[(df["solver"] == "al") & (df["study"] == "ch3-warm-strategy")]
    verdict, ev = _ranking_claim(d, "config", lambda c: "warm=primal-dual" in c, "cost",
                                 "n_grad")
    return Verdict("C5: the primal-dual warm start is the best warm start for AL.",
                   f"per IG problem, the best primal-dual configuration's median n_grad over "
                   f"solved runs is below every other configuration's (any initial penalty), "
                   f"bootstrap {LEVEL:.0%} intervals separated; overlap = tie; < {MIN_RUNS} "
                   f"runs or < {MIN_SOLVED} solved = insufficient data",
                   verdict, ev, "robobench suite ch3-warm-strategy && robobench report")


def c6(df: pd.DataFrame) -> Verdict:
    d = df[df["n_comp"] > 0]
    groups = {"classic MPCC set": d[_tagged(d, "mpcc-test-set")]}
    contact = d[_tagged(d, "contact")]
    for robot, g in contact.groupby("robot", sort=True):
        groups[f"contact problems ({robot or 'no robot'})"] = g
    outcomes, parts = [], []
    for label, g in groups.items():
        if g.empty:
            continue
        st = {str(s): stats(gs, str(s)) for s, gs in g.groupby("solver", sort=True)}
        rivals = ("ipopt", "slsqp")
        missing = [s for s in ("al", *rivals) if s not in st]
        if missing:
            outcomes.append("insufficient")
            parts.append(f"{label} → insufficient (not run: {', '.join(missing)}): "
                         + "; ".join(s.text() for s in st.values()))
            continue
        res = {r: compare(st["al"], st[r], "rate") for r in rivals}
        vals = set(res.values())
        out = ("reproduced" if vals == {"better"} else "refuted" if "worse" in vals
               else "insufficient" if "insufficient" in vals else "tie")
        outcomes.append(out)
        forms = ", ".join(sorted(g["formulation"].unique()))
        parts.append(_group_text(f"{label} (formulations {forms})", out, st,
                                 "; ".join(f"al vs {r}: {v}" for r, v in res.items())))
    return Verdict("C6: AL handles complementarity problems where IPOPT and SLSQP struggle.",
                   f"per problem group, al's success rate (solved: verified with MPCC residual "
                   f"≤ 1e-6, second order not failing), over every formulation the study ran, "
                   f"is above both ipopt's and slsqp's with Wilson {LEVEL:.0%} intervals "
                   f"separated; overlap = tie; a rival not run or < {MIN_RUNS} runs per solver "
                   f"= insufficient data",
                   combine(outcomes), ". ".join(parts),
                   "robobench suite mpcc-quick (or mpcc) && robobench suite ch4-contact && "
                   "robobench report")


def agreement_table(df: pd.DataFrame, rtol: float = AGREE_RTOL) -> pd.DataFrame:
    """Per (problem, config): runs, verified runs, runs that agree (verified and within
    ``rtol`` of f*), the farthest verified f and its relative difference from f*, the best f
    among all verified runs of the problem; the difference is relative to max(|f*|, 1), so
    that a near-zero optimum does not turn rounding into a disagreement. Claim C7's numbers
    (the validation section draws them)."""
    rows = []
    for prob, gp in df.groupby("problem", sort=True):
        ver = gp[gp["verified"] & np.isfinite(gp["f"])]
        f_star = float(ver["f"].min()) if len(ver) else math.nan
        scale = max(abs(f_star), 1.0) if np.isfinite(f_star) else math.nan
        for cfg, g in gp.groupby("config", sort=True):
            v = g[g["verified"] & np.isfinite(g["f"])]
            if len(v) and np.isfinite(f_star):
                dev = (v["f"] - f_star).abs() / scale
                worst = v.loc[dev.idxmax()]
                rel, f = float(dev.max()), float(worst["f"])
                n_agree = int((dev <= rtol).sum())
            else:
                rel, f, n_agree = math.nan, math.nan, 0
            agrees = ("not verified" if not len(v) else
                      "yes" if n_agree == len(g) else "no")
            rows.append((prob, cfg, int(len(g)), int(len(v)), n_agree, f, f_star, rel,
                         agrees))
    return pd.DataFrame(rows, columns=["problem", "config", "runs", "verified", "agree", "f",
                                       "f_best", "max_rel_diff", "agrees"])


def c7(df: pd.DataFrame) -> Verdict:
    d = df[_tagged(df, "same-optimum") & (df["disturbance"] == 0)]
    tab = agreement_table(d)
    outcomes, parts = [], []
    for prob, g in tab.groupby("problem", sort=True):
        n, k = int(g["runs"].sum()), int(g["agree"].sum())
        lo, hi = wilson(k, n)
        out = "reproduced" if k == n else "refuted"
        outcomes.append(out)
        off = [f"{r.config} ({r.agree}/{r.runs} agree"
               + (f", max rel. diff {r.max_rel_diff:.1e})" if np.isfinite(r.max_rel_diff)
                  else ", none verified)")
               for r in g.itertuples() if r.agrees != "yes"]
        parts.append(f"{prob} → {out}: {k}/{n} runs of {len(g)} configs agree "
                     f"[{lo:.2f}, {hi:.2f}]" + (f"; off: {', '.join(off)}" if off else ""))
    return Verdict("C7: all solvers reach the same optimum on the smooth trajectory problems.",
                   f"per problem, every run of every config is verified and within "
                   f"{AGREE_RTOL:g} (relative to max(|f*|, 1)) of f*, the best verified f; one "
                   f"disagreeing run refutes it (a universal claim: no minimum sample; the "
                   f"Wilson {LEVEL:.0%} interval of the agreement rate is shown)",
                   combine(outcomes), ". ".join(parts),
                   "robobench suite ch4-validation && robobench report")


CLAIMS: tuple[Callable[[pd.DataFrame], Verdict], ...] = (c1, c2, c3, c4, c5, c6, c7)


def verdicts(df: pd.DataFrame) -> list[Verdict]:
    return [rule(df) for rule in CLAIMS]
