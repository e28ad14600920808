"""The study's claims C1-C7, each with a verdict computed from the stored runs.

Every verdict is a rule over the store (stated next to it in the report), never a hand-written
sentence: *reproduced* when the claim holds on every problem it covers, *refuted* when it holds
on none, *mixed* otherwise, and *no data* when the suite behind it has not been run. Success is
always ``solved`` (robobench's own verification), costs are medians over solved runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from robobench.problems.registry import problem_tags

#: the family of the chapter-3 inverse-geometry problems (claims C1-C5)
IG_FAMILY = "ig"
AGREE_RTOL = 1e-6


def _tagged(df: pd.DataFrame, tag: str) -> pd.Series:
    """Rows whose problem carries ``tag`` (problems.registry.PROBLEM_TAGS)."""
    names = {n for n in df["problem_name"].unique() if tag in problem_tags(n)}
    return df["problem_name"].isin(names)


def _ig(df: pd.DataFrame) -> pd.Series:
    return df["family"] == IG_FAMILY


@dataclass
class Verdict:
    claim: str
    rule: str
    verdict: str
    evidence: str
    command: str


def _verdict(flags: list[bool]) -> str:
    if not flags:
        return "no data"
    return "reproduced" if all(flags) else "refuted" if not any(flags) else "mixed"


def _rate(g: pd.DataFrame) -> float:
    return float(g["solved"].mean()) if len(g) else float("nan")


def _median(g: pd.DataFrame, col: str = "n_grad") -> float:
    ok = g[g["solved"]]
    return float(ok[col].median()) if len(ok) else float("inf")


def _ranking(df: pd.DataFrame, key: str) -> pd.DataFrame:
    """Per (problem_name, key): success rate, median n_grad and time over solved runs."""
    rows = []
    for (prob, k), g in df.groupby(["problem_name", key]):
        rows.append({"problem": prob, key: k, "solved": f"{int(g['solved'].sum())}/{len(g)}",
                     "rate": _rate(g), "median_n_grad": _median(g),
                     "median_time": _median(g, "wall_time")})
    return pd.DataFrame(rows)


def _best(t: pd.DataFrame, key: str, by: tuple[str, ...] = ("rate", "median_n_grad")
          ) -> dict[str, str]:
    """The best ``key`` per problem: highest success rate, then lowest cost."""
    out: dict[str, str] = {}
    if t.empty:
        return out
    for prob, g in t.groupby("problem"):
        g = g.assign(neg_rate=-g["rate"])
        order = ["neg_rate" if b == "rate" else b for b in by]
        out[prob] = str(g.sort_values(order).iloc[0][key])
    return out


def _fmt(t: pd.DataFrame, key: str) -> str:
    parts = []
    for _, r in t.iterrows():
        parts.append(f"{r['problem']} {r[key]}: {r['solved']}, n_grad {r['median_n_grad']:g}, "
                     f"{r['median_time'] * 1e3:.1f} ms")
    return "; ".join(parts)


def c1(df: pd.DataFrame) -> Verdict:
    d = df[(df["start"] == "random") & _ig(df)]
    t = _ranking(d, "solver")
    best = _best(t, "solver")
    flags = [b in ("ipopt", "casadi-ipopt") for b in best.values()]
    return Verdict("C1: IPOPT is the best solver from random starts (IG problems).",
                   "best = highest verified success rate, then lowest median n_grad; "
                   "reproduced if an IPOPT adapter is best on every IG problem",
                   _verdict(flags), f"best: {best}. " + _fmt(t, "solver"),
                   "robobench suite ch3-random && robobench report")


def c2(df: pd.DataFrame) -> Verdict:
    d = df[(df["start"] == "warm") & _ig(df) & (df["study"] != "ch3-inner")
           & (df["study"] != "ch3-warm-strategy")]
    t = _ranking(d, "config")
    best = _best(t, "config", ("median_n_grad", "rate"))
    flags = [b.startswith("slsqp") for b in best.values()]
    return Verdict("C2: SLSQP is the most efficient solver when warm started.",
                   "most efficient = lowest median n_grad over solved warm-started runs "
                   "(all disturbances); reproduced if SLSQP is lowest on every IG problem",
                   _verdict(flags), f"lowest: {best}. " + _fmt(t, "config"),
                   "robobench suite ch3-warmstart && robobench report")


def c3(df: pd.DataFrame) -> Verdict:
    flags, ev = [], []
    for prob in sorted(df.loc[_ig(df), "problem_name"].unique()):
        cold = df[(df["start"] == "random") & (df["problem_name"] == prob)
                  & (df["solver"] == "ipopt")]
        for warm in ("primal", "primal-dual"):
            w = df[(df["start"] == "warm") & (df["problem_name"] == prob)
                   & (df["solver"] == "ipopt") & (df["warm"] == warm)]
            if len(cold) and len(w):
                ratio = _median(w) / _median(cold)
                if warm == "primal":
                    flags.append(bool(ratio > 0.5))
                ev.append(f"{prob} ipopt[{warm}] warm/cold median n_grad = {_median(w):g}/"
                          f"{_median(cold):g} = {ratio:.2f}")
    return Verdict("C3: IPOPT does not benefit from warm starts.",
                   "reproduced if IPOPT's primal warm start needs more than half the median "
                   "n_grad of its random starts on every IG problem (primal-dual shown beside)",
                   _verdict(flags), "; ".join(ev) or "",
                   "robobench suite ch3-random && robobench suite ch3-warmstart")


def c4(df: pd.DataFrame) -> Verdict:
    d = df[(df["solver"] == "al") & (df["study"] == "ch3-inner")]
    t = _ranking(d, "inner")
    best = _best(t, "inner", ("rate", "median_time"))
    flags = [b == "tron" for b in best.values()]
    return Verdict("C4: TRON is the best inner solver of the augmented Lagrangian.",
                   "best = highest success rate, then lowest median wall time, on the warm-start "
                   "grid; reproduced if tron is best on every IG problem",
                   _verdict(flags), f"best: {best}. " + _fmt(t, "inner"),
                   "robobench suite ch3-inner && robobench report")


def c5(df: pd.DataFrame) -> Verdict:
    d = df[(df["solver"] == "al") & (df["study"] == "ch3-warm-strategy")]
    t = _ranking(d, "config")
    best = _best(t, "config", ("median_n_grad", "rate"))
    flags = ["warm=primal-dual" in b for b in best.values()]
    return Verdict("C5: the primal-dual warm start is the best warm start for AL.",
                   "best = lowest median n_grad over solved runs (any initial penalty); "
                   "reproduced if a primal-dual configuration is best on every IG problem",
                   _verdict(flags),
                   f"best: {best}. " + _fmt(t, "config"),
                   "robobench suite ch3-warm-strategy && robobench report")


def c6(df: pd.DataFrame) -> Verdict:
    d = df[df["n_comp"] > 0]
    flags, ev = [], []
    groups = {"classic MPCC set": d[_tagged(d, "mpcc-test-set")]}
    contact = d[_tagged(d, "contact")]
    for robot, g in contact.groupby("robot", sort=True):
        groups[f"contact problems ({robot or 'no robot'})"] = g
    for label, g in groups.items():
        pe = g[g["formulation"] == "product-eq"]
        if pe.empty or "al" not in set(pe["solver"]):
            continue
        rates = pe.groupby("solver")["solved"].agg(["sum", "count"])
        best_rate = (rates["sum"] / rates["count"]).max()
        al_rate = rates.loc["al", "sum"] / rates.loc["al", "count"]
        flags.append(bool(al_rate >= best_rate))
        ev.append(f"{label} (product-eq): " + ", ".join(
            f"{s} {int(r['sum'])}/{int(r['count'])}" for s, r in rates.iterrows()))
    return Verdict("C6: AL handles complementarity problems where IPOPT and SLSQP struggle.",
                   "reproduced if al has the highest verified success rate (solved: verified, "
                   "complementarity <= 1e-6, objective within 1e-4 of the best known) with the "
                   "study's product-eq formulation on every problem group",
                   _verdict(flags), "; ".join(ev),
                   "robobench suite mpcc && robobench suite ch4-contact && robobench report")


def c7(df: pd.DataFrame) -> Verdict:
    d = df[_tagged(df, "same-optimum") & (df["disturbance"] == 0)]
    flags, ev = [], []
    for prob, g in d.groupby("problem"):
        ok = g[g["verified"]]
        if ok.empty:
            flags.append(False)
            ev.append(f"{prob}: nothing verified")
            continue
        fbest = ok["f"].min()
        rel = (g["f"] - fbest).abs() / max(1.0, abs(fbest))
        agree = g["verified"] & (rel <= AGREE_RTOL)
        flags.append(bool(agree.all()))
        off = ", ".join(f"{c} ({'unverified' if not v else f'{r:.1e}'})"
                        for c, v, r, a in zip(g["config"], g["verified"], rel, agree,
                                              strict=True) if not a)
        ev.append(f"{prob}: {int(agree.sum())}/{len(g)} agree" + (f", off: {off}" if off else ""))
    return Verdict("C7: all solvers reach the same optimum on the smooth trajectory problems.",
                   f"reproduced if every run is verified and within {AGREE_RTOL:g} (relative) of "
                   "the best verified f, on every problem", _verdict(flags), "; ".join(ev),
                   "robobench suite ch4-validation && robobench report")


CLAIMS: tuple[Callable[[pd.DataFrame], Verdict], ...] = (c1, c2, c3, c4, c5, c6, c7)


def verdicts(df: pd.DataFrame) -> list[Verdict]:
    return [rule(df) for rule in CLAIMS]
