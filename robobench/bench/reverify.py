"""Re-verify stored runs with today's verifier and say which verdicts change.

Every row keeps its point and multipliers (x, lam_g, lam_x), so when kkt.py changes, a store
need not be rerun: each row's problem is rebuilt (the same id, formulation, disturbance and, for
a homotopy, its last stage's eps) and its point checked again. The store is only read; the new
verdicts are returned (and written to a CSV on request) beside the stored ones.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from typing import Any

import numpy as np

from robobench.bench.spec import MPCC_HOMOTOPY, transcription
from robobench.bench.store import Store
from robobench.bench.worker import HOMOTOPY_EPS, solved_flag
from robobench.kkt import Verification, verify
from robobench.nlp import NLP
from robobench.problems import build_problem

_EPS = re.compile(r"homotopy stage eps=([0-9.eE+-]+)")


def rebuild(row: dict[str, Any]) -> NLP:
    """The NLP a stored row was verified on."""
    nlp = build_problem(row["problem"], transcription(row["formulation"]))
    if row.get("disturbance"):
        nlp = nlp.disturb(float(row["disturbance"]), int(row["seed"]))
    if row["formulation"] == MPCC_HOMOTOPY:
        m = _EPS.search(str(row.get("message") or ""))
        nlp = nlp.with_eps(float(m.group(1)) if m else HOMOTOPY_EPS[-1])
    return nlp


def _vec(v: Any) -> np.ndarray | None:
    if v is None:
        return None
    a = np.asarray(v, float).reshape(-1)
    return a


def reason_class(text: str) -> str:
    """A verdict's reason without its numbers: 'stationarity > 1e-06; MPCC residual > ...'."""
    parts = [re.sub(r"\s*[-+0-9.]+e[-+][0-9]+\s*>.*", "", p.strip()) for p in
             str(text).split(";")]
    return "; ".join(p for p in parts if p) or str(text)


def reverify_rows(df: Any) -> Iterator[dict[str, Any]]:
    """One record per stored row with a point: the stored and the new verdict."""
    for row in df.to_dict("records"):
        x = _vec(row.get("x"))
        if x is None or row.get("n") is None or (isinstance(row.get("n"), float)
                                                 and math.isnan(row["n"])):
            continue
        try:
            nlp = rebuild(row)
        except Exception as exc:  # a problem that no longer builds: say so, go on
            yield {**_ids(row), "new_verified": False, "new_solved": False,
                   "new_reason": f"rebuild failed: {exc}", "second_order": "skipped",
                   "second_order_min_eig": math.nan}
            continue
        if x.size != nlp.n:
            continue
        v: Verification = verify(nlp, x, _vec(row.get("lam_g")), _vec(row.get("lam_x")))
        yield {**_ids(row), "new_verified": bool(v.verified), "new_solved": solved_flag(v),
               "new_reason": v.reason, "second_order": v.second_order,
               "second_order_min_eig": v.second_order_min_eig,
               "second_order_reason": v.second_order_reason,
               "new_stationarity": v.stationarity, "new_source": v.stationarity_source,
               "mpcc_residual": v.mpcc_residual}


def _ids(row: dict[str, Any]) -> dict[str, Any]:
    return {k: row.get(k) for k in ("run_key", "study", "problem", "problem_name",
                                    "formulation", "solver", "status", "f", "f_best",
                                    "verified", "solved", "verify_reason", "stationarity",
                                    "stationarity_scaled", "complementarity",
                                    "stationarity_source")}


def reverify_store(results: str, problem_glob: str | None = None) -> Any:
    """A DataFrame of every stored row with a point, old and new verdicts side by side."""
    import fnmatch

    import pandas as pd

    df = Store(results).runs(heavy=True)
    if problem_glob:
        df = df[[fnmatch.fnmatch(str(p), problem_glob) for p in df["problem"]]]
    return pd.DataFrame(list(reverify_rows(df)))


def changes(table: Any) -> Any:
    """Rows whose verified or solved verdict changed, grouped into classes with counts."""
    t = table.copy()
    t["change"] = [
        ("verified " if a != b else "") + ("solved " if c != d else "")
        for a, b, c, d in zip(t["verified"].fillna(False).astype(bool), t["new_verified"],
                              t["solved"].fillna(False).astype(bool), t["new_solved"],
                              strict=True)]
    t = t[t["change"] != ""]
    if t.empty:
        return t
    t["transition"] = [f"{'solved' if s else 'unsolved'} -> {'solved' if n else 'unsolved'}"
                       f" (verified {int(bool(v))}->{int(bool(nv))})"
                       for s, n, v, nv in zip(t["solved"].fillna(False), t["new_solved"],
                                              t["verified"].fillna(False), t["new_verified"],
                                              strict=True)]
    t["why"] = [reason_class(r) if not nv else f"second order {so}"
                for r, nv, so in zip(t["new_reason"], t["new_verified"], t["second_order"],
                                     strict=True)]
    return (t.groupby(["transition", "solver", "problem_name", "why"], dropna=False)
            .agg(runs=("run_key", "size"),
                 min_eig=("second_order_min_eig", "min"),
                 stationarity=("new_stationarity", "max"))
            .reset_index().sort_values("runs", ascending=False))
