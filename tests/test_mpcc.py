"""The classic MPCC set (robobench/problems/mpcc.py): transcription checks.

Each problem's published solution must be feasible and attain f_best (catches a wrong sign or
coefficient in the transcription); derivatives match finite differences; and a quick IPOPT solve
from the MacMPEC start reaches f_best on most of the set (a wrong f_best or a broken problem
shows up as a drop in that count).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robobench.kkt import DEFAULT_TOLERANCES, verify
from robobench.nlp import NLP, finite_difference_check
from robobench.problems.mpcc import contact_mode
from robobench.problems.registry import build_problem, get_problem_spec, problem_names

NAMES = [n for n in problem_names()
         if get_problem_spec(n).builder.__module__ == "robobench.problems.mpcc"]


def _violation(nlp: NLP, x: np.ndarray) -> float:
    g = nlp.g_raw(x)
    parts = [np.maximum(nlp.lbg - g, 0), np.maximum(g - nlp.ubg, 0),
             np.maximum(nlp.lbx - x, 0), np.maximum(x - nlp.ubx, 0)]
    return float(max(np.max(p, initial=0.0) for p in parts))


def _reached(nlp: NLP, x: np.ndarray, f: float) -> bool:
    fb = nlp.meta.f_best
    return abs(f - fb) <= 1e-3 * max(1.0, abs(fb)) and nlp.comp_residual(x) <= 1e-3


def _ipopt(nlp: NLP) -> tuple[np.ndarray, float, dict, np.ndarray, np.ndarray]:
    solver = ca.nlpsol("s", "ipopt",
                       {"x": nlp.sym_x, "p": nlp.sym_p, "f": nlp.sym_f, "g": nlp.sym_g},
                       {"print_time": 0, "ipopt.print_level": 0, "ipopt.max_iter": 3000,
                        "ipopt.sb": "yes"})
    r = solver(x0=nlp.x0, p=nlp.p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    return (np.array(r["x"]).ravel(), float(r["f"]), solver.stats(),
            np.array(r["lam_g"]).ravel(), np.array(r["lam_x"]).ravel())


def test_set_size_and_metadata() -> None:
    assert len(NAMES) >= 15
    for name in NAMES:
        nlp = build_problem(name)
        d = nlp.definition
        assert nlp.meta.family == "mpcc" and name.startswith("mpcc-")
        assert nlp.meta.n_comp >= 1 and d.f_best is not None
        assert "MacMPEC" in d.info["source"] or "Floudas" in d.info["source"]
        assert d.start_lb is not None and np.all(np.asarray(d.start_lb) < d.start_ub)
        sol = d.info.get("solution")
        assert (sol is not None) == d.info["attained"]
        if sol is not None:  # the start box is meant to contain the solution
            assert np.all(sol >= np.asarray(d.start_lb) - 1e-12), name
            assert np.all(sol <= np.asarray(d.start_ub) + 1e-12), name


@pytest.mark.parametrize("name", NAMES)
def test_solution_feasible_and_optimal(name: str) -> None:
    nlp = build_problem(name, "product-eq")
    sol = nlp.definition.info.get("solution")
    if sol is None:
        pytest.skip(f"{name}: infimum not attained")
    assert sol.shape == (nlp.n,)
    assert _violation(nlp, sol) <= 1e-6
    assert nlp.comp_residual(sol) <= 1e-6
    fb = nlp.meta.f_best
    assert abs(nlp.f_raw(sol) - fb) <= 1e-4 * max(1.0, abs(fb))


@pytest.mark.parametrize("name", NAMES)
def test_derivatives(name: str) -> None:
    for form in ("product-eq", "scholtes:1e-4"):
        nlp = build_problem(name, form)
        for x in (nlp.x0, nlp.random_start(3)):
            errs = finite_difference_check(nlp, x)
            assert max(errs.values()) < 1e-6, (name, form, errs)


def test_dempe_infimum_is_approached() -> None:
    """dempe's f_best is an infimum: along x = z^2, z = 3/(1+2w) f tends to 28.25 as w grows."""
    nlp = build_problem("mpcc-dempe")
    fs = []
    for w in (1.0, 1e2, 1e5):
        z = 3 / (1 + 2 * w)
        x = np.array([z * z, z, w])
        assert _violation(nlp, x) <= 1e-9 and nlp.comp_residual(x) <= 1e-9
        fs.append(nlp.f_raw(x))
    assert fs[0] > fs[1] > fs[2] > 28.25 and fs[2] - 28.25 < 1e-3


def test_ipopt_reaches_f_best() -> None:
    """Quick IPOPT solve of every problem from its MacMPEC start, on two transcriptions.

    Counts the problems that reach f_best (|f - f_best| <= 1e-3 max(1, |f_best|), complementarity
    residual <= 1e-3); at the time of writing 33/34 (scholtes:1e-8) and 29/34 (product-eq). Every
    point IPOPT reports as solved on the relaxed problem must pass robobench's KKT check unless
    its pairs are not complementary to kkt.Tolerances.mpcc (then that alone must fail it:
    a Scholtes point with G*H = 1e-8 can have min(G, H) = 5e-5).
    """
    counts = {}
    for form in ("scholtes:1e-8", "product-eq"):
        reached = []
        for name in NAMES:
            nlp = build_problem(name, form)
            x, f, stats, lam_g, lam_x = _ipopt(nlp)
            if _reached(nlp, x, f):
                reached.append(name)
            if form.startswith("scholtes") and stats["return_status"] == "Solve_Succeeded":
                v = verify(nlp, x, lam_g, lam_x)
                assert v.verified or v.reason.startswith("MPCC residual"), (name, v.reason)
                assert v.verified == (v.mpcc_residual <= DEFAULT_TOLERANCES.mpcc), name
        counts[form] = reached
        print(f"{form}: {len(reached)}/{len(NAMES)} reach f_best; missed:",
              sorted(set(NAMES) - set(reached)))
    assert len(counts["scholtes:1e-8"]) >= 24
    assert len(counts["product-eq"]) >= 22


def test_contact_mode() -> None:
    nlp = build_problem("mpcc-scholtes5")  # pairs (z1, z3), (z2, z3)
    assert contact_mode(nlp, np.array([1.0, 2.0, 0.0])) == "HH"
    assert contact_mode(nlp, np.array([0.0, 2.0, 0.0])) == "BH"
    assert contact_mode(nlp, np.array([0.0, 0.0, 1.0])) == "GG"
    assert contact_mode(nlp, np.array([1.0, 1.0, 1.0])) == "--"
    assert contact_mode(nlp, np.array([1e-7, 2.0, 0.0]), tol=1e-6) == "BH"
    assert contact_mode(build_problem("hs071"), np.ones(4)) == ""
