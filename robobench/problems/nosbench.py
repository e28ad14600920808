"""NOSBENCH files: MPCCs as JSON with CasADi serializations, read and written.

NOSBENCH (Nurkanović, Pozharskiy & Diehl 2024; github.com/nosnoc/nosbench) ships its 603
MPCCs from nonsmooth optimal control as JSON files describing::

    min f(w, p)   s.t.   lbw <= w <= ubw,   lbg <= g(w, p) <= ubg,   0 <= G(w, p) ⟂ H(w, p) >= 0

Fields (the "casadi" form of the repository, problems/casadi/*.json):

- ``w``, ``p``: the symbols, as ``SX.serialize()`` text;
- ``w0``, ``lbw``, ``ubw``, ``p0``, ``lbg``, ``ubg``: number lists (``Infinity``/``-Infinity``
  as JSON extensions, which Python's json module reads and writes);
- ``g_fun``, ``G_fun``, ``H_fun``, ``augmented_objective_fun`` (the objective f(w, p)) and
  ``objective_fun``: ``Function.serialize()`` text of functions of ``(w, p)``.

Exported files carry one more field, ``robobench`` (ignored by other readers): the problem id,
the random-start box, f_best, the robot and the disturbance indices and scale, so that a file
read back gives the same runs as the problem it came from (the same random starts, the same
success test). What was checked against the repository and what is assumed is stated in
docs/mpcc.md ("NOSBENCH files"). A file becomes a :class:`~robobench.nlp.ProblemDef` of
family ``mpcc`` (problem id ``nosbench:PATH``), and any robobench problem can be written in the
format (``robobench export PROBLEM --format nosbench``) so that other tools run robobench's
robot MPCCs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from robobench.errors import BadInput
from robobench.nlp import ProblemDef

REQUIRED = ("w", "w0", "lbw", "ubw", "g_fun", "lbg", "ubg", "G_fun", "H_fun")
#: the objective's field, then the names older files use for it (run_benchmark.m: f_fun)
OBJECTIVE_FIELDS = ("augmented_objective_fun", "objective_fun", "f_fun")


def _symbols(text: str, where: str) -> ca.SX | ca.MX:
    for kind in (ca.SX, ca.MX):
        try:
            return kind.deserialize(text)
        except RuntimeError:
            continue
    raise BadInput(f"{where}: not a serialized CasADi SX or MX symbol")


def _function(data: dict[str, Any], key: str, where: str) -> ca.Function:
    try:
        return ca.Function.deserialize(data[key])
    except (RuntimeError, TypeError) as exc:
        raise BadInput(f"{where}: field {key!r} is not a serialized CasADi Function "
                       f"({str(exc).splitlines()[0][:120]})") from None


def _numbers(data: dict[str, Any], key: str, n: int, where: str) -> np.ndarray:
    try:
        v = np.asarray(data[key], dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise BadInput(f"{where}: field {key!r} is not a list of numbers") from None
    if v.size != n:
        raise BadInput(f"{where}: field {key!r} has {v.size} entries, expected {n}")
    return v


def read(path: str | Path) -> dict[str, Any]:
    """The JSON object of a NOSBENCH file; BadInput if it is not one."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"nosbench: cannot read {str(p)!r}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise BadInput(f"nosbench file {p.name}: malformed JSON: {exc}") from None
    if not isinstance(data, dict):
        raise BadInput(f"nosbench file {p.name}: expected a JSON object")
    missing = [k for k in REQUIRED if k not in data]
    if not any(k in data for k in OBJECTIVE_FIELDS):
        missing.append(OBJECTIVE_FIELDS[0])
    if missing:
        raise BadInput(f"nosbench file {p.name}: missing field(s) {', '.join(missing)}")
    return data


def load_definition(path: str | Path) -> ProblemDef:
    """A NOSBENCH file as a ProblemDef (the objective: ``augmented_objective_fun``)."""
    p = Path(path)
    data = read(p)
    where = f"nosbench file {p.name}"
    w = _symbols(data["w"], f"{where}: field 'w'")
    sym = type(w)
    p_sym = _symbols(data["p"], f"{where}: field 'p'") if data.get("p") else sym(0, 1)
    n, n_p = w.numel(), p_sym.numel()
    p0 = _numbers(data, "p0", n_p, where) if n_p else np.zeros(0)
    obj_key = next(k for k in OBJECTIVE_FIELDS if k in data)
    funs = {k: _function(data, k, where) for k in ("g_fun", "G_fun", "H_fun", obj_key)}
    for k, fun in funs.items():
        if fun.n_in() != 2 or fun.nnz_in(0) != n or fun.nnz_in(1) != n_p:
            raise BadInput(f"{where}: {k} takes {fun.n_in()} inputs of sizes "
                           f"{[fun.nnz_in(i) for i in range(fun.n_in())]}, expected (w, p) of "
                           f"sizes [{n}, {n_p}]")
    f, g, G, H = (ca.vec(funs[k](w, p_sym)) for k in (obj_key, "g_fun", "G_fun", "H_fun"))
    if f.numel() != 1:
        raise BadInput(f"{where}: the objective has {f.numel()} entries, expected 1")
    if G.numel() != H.numel():
        raise BadInput(f"{where}: G_fun has {G.numel()} entries and H_fun {H.numel()}")
    m = g.numel()
    extra = data.get("robobench") if isinstance(data.get("robobench"), dict) else {}

    def optional(key: str, size: int) -> np.ndarray | None:
        return None if extra.get(key) is None else _numbers(extra, key, size, where)

    idx = extra.get("disturb_idx")
    return ProblemDef(
        name=f"nosbench:{p}", family="mpcc", x=w, f=f, g=g,
        lbg=_numbers(data, "lbg", m, where), ubg=_numbers(data, "ubg", m, where),
        lbx=_numbers(data, "lbw", n, where), ubx=_numbers(data, "ubw", n, where),
        x0=_numbers(data, "w0", n, where), p=p_sym if n_p else None, p0=p0 if n_p else None,
        comp_G=G, comp_H=H, robot=str(extra.get("robot", "")),
        start_lb=optional("start_lb", n), start_ub=optional("start_ub", n),
        disturb_idx=None if idx is None else np.asarray(idx, dtype=int),
        disturb_scale=extra.get("disturb_scale"), f_best=extra.get("f_best"),
        info={"nosbench_file": str(p), "objective_field": obj_key,
              "exported_from": extra.get("problem", "")},
    )


def to_json(d: ProblemDef) -> dict[str, Any]:
    """A ProblemDef in the NOSBENCH fields (before transcription: the complementarity pairs
    stay pairs; ``objective_fun`` is the objective itself, robobench adds no penalty)."""
    sym = type(d.x)
    w = d.x
    p = d.p if d.p is not None and d.p.numel() > 0 else sym(0, 1)
    g = d.g if d.g is not None and d.g.numel() > 0 else sym(0, 1)
    G = d.comp_G if d.comp_G is not None else sym(0, 1)
    H = d.comp_H if d.comp_H is not None else sym(0, 1)
    n = w.numel()

    def fun(name: str, expr: Any) -> str:
        return ca.Function(name, [w, p], [expr], ["w", "p"], [name.removesuffix("_fun")]
                           ).serialize()

    def vec(v: Any, size: int) -> list[float]:
        return np.broadcast_to(np.asarray(v, dtype=float).reshape(-1), (size,)).tolist()

    objective = fun("objective_fun", d.f)
    return {
        "w": w.serialize(), "p": p.serialize(),
        "w0": vec(d.x0, n), "lbw": vec(d.lbx, n), "ubw": vec(d.ubx, n),
        "p0": vec(d.p0, p.numel()) if p.numel() else [],
        "g_fun": fun("g_fun", g), "lbg": vec(d.lbg, g.numel()), "ubg": vec(d.ubg, g.numel()),
        "G_fun": fun("G_fun", G), "H_fun": fun("H_fun", H),
        "augmented_objective_fun": fun("augmented_objective_fun", d.f),
        "objective_fun": objective,
        "robobench": {
            "problem": d.name, "robot": d.robot, "f_best": d.f_best,
            "start_lb": None if d.start_lb is None else vec(d.start_lb, n),
            "start_ub": None if d.start_ub is None else vec(d.start_ub, n),
            "disturb_idx": None if d.disturb_idx is None else [int(i) for i in d.disturb_idx],
            "disturb_scale": d.disturb_scale,
        },
    }


def write(d: ProblemDef, path: str | Path) -> Path:
    """Write a ProblemDef as a NOSBENCH JSON file (indented like the repository's files)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(to_json(d), indent=2) + "\n")
    return out
