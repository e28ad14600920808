"""Regenerate tests/data/collocation_reference.json: the collocation NLPs as built on the day
the construction was rewritten (issue 12), so that the rewrite is checked to give the same
transcription (f, g and the gradient at fixed points) and the same local solutions.

Run from the repository root: ``python tests/data/make_collocation_reference.py``. Only rerun it
when the transcription is meant to change (and say so in the commit).
"""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from robobench.kkt import verify
from robobench.problems.registry import build_problem
from robobench.solvers import get_solver

PROBLEMS = ("block-1d:N=10", "cartpole-swingup:N=10", "arm-reach:N=10",
            "arm-reach:N=10,poly=lagrange",
            "arm-two-walls:N=10", "arm-two-walls:N=10,friction=noslip",
            "arm-pick-place:N=10", "arm-pick-place:N=10,friction=noslip")
SOLVERS = ("al", "ipopt", "casadi-ipopt", "slsqp")
#: the perturbed evaluation point: x0 + PERTURB * N(0, 1) (seeded)
PERTURB = 1e-2
SEED = 12


def perturbed(nlp) -> np.ndarray:
    rng = np.random.default_rng(SEED)
    return nlp.x0 + PERTURB * rng.standard_normal(nlp.n)


def main() -> None:
    out: dict = {"perturb": PERTURB, "seed": SEED, "problems": {}}
    for pid in PROBLEMS:
        nlp = build_problem(pid)
        xp = perturbed(nlp)
        entry = {"n": nlp.n, "m": nlp.m, "n_comp": nlp.meta.n_comp,
                 "f_x0": nlp.f_raw(nlp.x0), "g_x0": nlp.g_raw(nlp.x0).tolist(),
                 "f_xp": nlp.f_raw(xp), "g_xp": nlp.g_raw(xp).tolist(),
                 "grad_xp": nlp.grad_raw(xp).tolist(), "lbg": nlp.lbg.tolist(),
                 "ubg": nlp.ubg.tolist(), "lbx": nlp.lbx.tolist(), "ubx": nlp.ubx.tolist(),
                 "solutions": {}}
        for name in SOLVERS:
            cls = get_solver(name)
            if not cls.available()[0]:
                continue
            t = time.perf_counter()
            res = cls().solve(nlp.copy(), nlp.x0, options={"max_time": 120})
            ver = verify(nlp, res.x, res.lam_g, res.lam_x)
            ok = bool(ver.verified)
            print(f"{pid:40s} {name:14s} {res.status.value:10s} verified={ok} "
                  f"f={res.f:.12g} ({time.perf_counter() - t:.1f} s)", flush=True)
            if ok:
                entry["solutions"][name] = {"f": float(res.f), "status": res.status.value}
        out["problems"][pid] = entry
    path = pathlib.Path(__file__).with_name("collocation_reference.json")
    path.write_text(json.dumps(out, indent=0) + "\n")


if __name__ == "__main__":
    main()
