"""quadruped-ig-mpcc (robobench/problems/contact.py): HyQ posture with solver-chosen contacts.

Checks the physics (centre of mass against Pinocchio, equilibrium at a constructed posture), the
derivatives, that the support=3 margin rules out a two-foot diagonal support while three feet
remain feasible, that noslip pins loaded feet, and that IPOPT solves every variant from the
reference start to a verified point with complementarity residual <= 1e-6.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import nnls

from robobench.errors import BadInput
from robobench.kkt import verify
from robobench.nlp import NLP, finite_difference_check
from robobench.problems.contact import (
    MARGIN_DIRECTIONS,
    SUPPORT_MARGIN,
    construct_feasible_posture,
    contact_mode,
)
from robobench.problems.registry import build_problem, parse_problem_id
from robobench.problems.robots import load_robot

VARIANTS = ["quadruped-ig-mpcc", "quadruped-ig-mpcc:support=3", "quadruped-ig-mpcc:noslip=1",
            "quadruped-ig-mpcc:support=3,noslip=1"]
FORM = "scholtes:1e-8"


def _violation(nlp: NLP, x: np.ndarray) -> float:
    g = nlp.g_raw(x)
    parts = [np.maximum(nlp.lbg - g, 0), np.maximum(g - nlp.ubg, 0),
             np.maximum(nlp.lbx - x, 0), np.maximum(x - nlp.ubx, 0)]
    return float(max(np.max(p, initial=0.0) for p in parts))


@functools.lru_cache(maxsize=16)
def _solve(pid: str, form: str = FORM) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    nlp = build_problem(pid, form)
    solver = ca.nlpsol("s", "ipopt",
                       {"x": nlp.sym_x, "p": nlp.sym_p, "f": nlp.sym_f, "g": nlp.sym_g},
                       {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes",
                        "ipopt.max_iter": 1000})
    r = solver(x0=nlp.x0, p=nlp.p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    return (np.array(r["x"]).ravel(), np.array(r["lam_g"]).ravel(),
            np.array(r["lam_x"]).ravel(), solver.stats()["return_status"])


def _feet_and_com(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = load_robot("hyq")
    model, data = r.model, r.model.createData()
    q = x[:r.nq]
    pin.framesForwardKinematics(model, data, q)
    P = np.array([data.oMf[model.getFrameId(f)].translation for f in r.feet])
    return P, pin.centerOfMass(model, data, q)


def test_com_matches_pinocchio() -> None:
    r = load_robot("hyq")
    com = r.com()
    data = r.model.createData()
    for q in [np.array(r.q_ref)] + [r.random_configuration(s) for s in range(5)]:
        ref = pin.centerOfMass(r.model, data, q)
        assert np.max(np.abs(np.asarray(com(q)).ravel() - ref)) < 1e-10


@pytest.mark.parametrize("pid", VARIANTS)
def test_sizes_and_parameters(pid: str) -> None:
    nlp = build_problem(pid, "product-eq")
    _, params, canon = parse_problem_id(pid)
    assert canon.startswith("quadruped-ig-mpcc:noslip=")
    n = 23 + 16 * (params["support"] == 3) + 4 * params["noslip"]
    pairs = 4 + 4 * (params["support"] == 3) + 4 * params["noslip"]
    assert (nlp.n, nlp.meta.n_comp, nlp.meta.family, nlp.meta.robot) == (n, pairs, "mpcc", "hyq")
    # product-eq stays square enough for IPOPT: no more equality rows than variables
    assert nlp.meta.n_eq <= nlp.n
    d = nlp.definition
    assert len(d.info["constraints"]) == d.g.numel()
    assert len(d.info["pair_names"]) == pairs
    assert np.array_equal(d.p0, load_robot("hyq").q_ref)
    other = nlp.disturb(0.1, seed=1)
    assert not np.allclose(other.p[:15], nlp.p[:15]) and np.allclose(other.p[15:], nlp.p[15:])


def test_bad_parameters() -> None:
    with pytest.raises(BadInput):
        build_problem("quadruped-ig-mpcc:support=2")
    with pytest.raises(BadInput):
        build_problem("quadruped-ig-mpcc:noslip=2")


@pytest.mark.parametrize("target", [0, 1, 7])
def test_constructed_posture_is_feasible(target: int) -> None:
    built = construct_feasible_posture(target)
    P, c = _feet_and_com(built["y"])
    assert np.allclose(P[0], built["p_star"], atol=1e-12) and P[0, 2] >= 0.06 - 1e-9
    assert np.max(np.abs(P[1:, 2])) < 1e-10  # three feet on the ground
    f = built["f"]
    assert f[0] == 0 and np.all(f[1:] > 0) and abs(f.sum() - 1) < 1e-12
    assert np.allclose(f @ P[:, :2], c[:2], atol=1e-12)  # moments about the CoM vanish
    for pid in VARIANTS:
        nlp = build_problem(f"{pid}{',' if ':' in pid else ':'}target={target}", "product-eq")
        x = nlp.definition.info["feasible_point"]
        assert _violation(nlp, x) <= 1e-9, pid
        assert nlp.comp_residual(x) <= 1e-9, pid
        assert contact_mode(nlp, x)[:4] == "GHHH", pid
        assert np.allclose(nlp.definition.info["target"], built["p_star"])


@pytest.mark.parametrize("pid", VARIANTS)
def test_derivatives(pid: str) -> None:
    nlp = build_problem(pid, "product-eq")
    for x in (nlp.random_start(0), nlp.definition.info["feasible_point"]):
        errs = finite_difference_check(nlp, x)
        assert max(errs.values()) < 1e-6, errs


@pytest.mark.parametrize("pid", VARIANTS)
def test_ipopt_from_reference_start(pid: str) -> None:
    nlp = build_problem(pid, FORM)
    x, lam_g, lam_x, status = _solve(pid)
    assert status == "Solve_Succeeded"
    assert nlp.comp_residual(x) <= 1e-6
    assert _violation(nlp, x) <= 1e-6
    assert verify(nlp, x, lam_g, lam_x).verified
    mode = contact_mode(nlp, x)
    assert mode[0] == "G"  # LF at the target, in the air, carrying nothing
    P, _ = _feet_and_com(x)
    assert np.allclose(P[0], nlp.definition.info["target"], atol=1e-6)


def test_plain_optimum_is_a_diagonal_support_that_support3_excludes() -> None:
    nlp = build_problem(VARIANTS[0], FORM)
    x, *_ = _solve(VARIANTS[0])
    f = x[nlp.definition.var_blocks["f"]]
    loaded = f > 1e-6
    assert loaded.tolist() == [False, True, True, False]  # RF and LH: the diagonal
    # the support=3 margin needs the CoM displaced by delta to be supported by the same feet:
    # impossible on a segment (nonnegative least squares leaves a residual ~ delta)
    P, c = _feet_and_com(x)
    A = np.vstack([np.ones(2), P[loaded, 0], P[loaded, 1]])
    residuals = [nnls(A, np.concatenate([[1.0], c[:2] + SUPPORT_MARGIN * np.asarray(d)]))[1]
                 for d in MARGIN_DIRECTIONS]
    assert min(residuals) > 0.3 * SUPPORT_MARGIN
    # while the support=3 solution stands on three feet, CoM margin certified by fv >= 0
    nlp3 = build_problem(VARIANTS[1], FORM)
    x3, *_ = _solve(VARIANTS[1])
    assert contact_mode(nlp3, x3)[:4] == "GHHH"
    assert np.all(x3[nlp3.definition.var_blocks["f"]][1:] > 1e-3)
    assert nlp3.f_raw(x3) > nlp.f_raw(x)


def test_noslip_keeps_loaded_feet_at_their_stance() -> None:
    for pid in (VARIANTS[2], VARIANTS[3]):
        nlp = build_problem(pid, FORM)
        x, *_ = _solve(pid)
        P, _ = _feet_and_com(x)
        stance = np.array(nlp.definition.info["stance"])
        f = x[nlp.definition.var_blocks["f"]]
        for i in np.flatnonzero(f > 1e-3):
            assert np.max(np.abs(P[i, :2] - stance[i, :2])) < 1e-6, (pid, i)
    # without noslip the loaded feet do slide
    x, *_ = _solve(VARIANTS[0])
    P, _ = _feet_and_com(x)
    stance = np.array(build_problem(VARIANTS[0]).definition.info["stance"])
    assert np.max(np.abs(P[1:3, :2] - stance[1:3, :2])) > 1e-3


def test_casadi_ipopt_adapter() -> None:
    """The same solve through robobench's adapter, as the benchmark runs it."""
    from robobench.solvers import Status, get_solver

    cls = get_solver("casadi-ipopt")
    ok, reason = cls.available()
    if not ok:
        pytest.skip(reason)
    nlp = build_problem("quadruped-ig-mpcc:support=3", FORM)
    res = cls().solve(nlp, nlp.x0, options={"max_iter": 500})
    assert res.status in (Status.CONVERGED, Status.ACCEPTABLE)
    assert nlp.comp_residual(res.x) <= 1e-6
    assert verify(nlp, res.x, res.lam_g, res.lam_x).verified
    assert contact_mode(nlp, res.x)[:4] == "GHHH"
