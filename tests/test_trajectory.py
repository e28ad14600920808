"""Trajectory problems: registry, sizes, derivatives, solver agreement, contacts, plot data."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robobench.errors import BadInput
from robobench.kkt import verify
from robobench.nlp import NLP, finite_difference_check
from robobench.problems.collocation import layout_of
from robobench.problems.registry import build_problem, get_problem_spec, problem_names
from robobench.problems.trajectory import trajectory_from_solution
from robobench.solvers import get_solver

PROBLEMS = ("block-1d", "cartpole-swingup", "arm-reach", "arm-two-walls", "arm-pick-place")
#: Kelly's branch of the swing-up in the continuous limit (Hermite-Simpson, N = 200: 58.80767)
CARTPOLE_LIMIT = 58.80767


def ipopt(nlp: NLP, x0: np.ndarray | None = None, tol: float = 1e-10
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """casadi nlpsol ipopt on the NLP's symbolic pieces (the reference solver of these tests)."""
    S = ca.nlpsol("s", "ipopt", {"x": nlp.sym_x, "f": nlp.sym_f, "g": nlp.sym_g,
                                 "p": nlp.sym_p},
                  {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes",
                   "ipopt.tol": tol, "ipopt.max_iter": 3000})
    r = S(x0=nlp.x0 if x0 is None else x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg,
          ubg=nlp.ubg, p=nlp.p)
    return (np.asarray(r["x"]).ravel(), np.asarray(r["lam_g"]).ravel(),
            np.asarray(r["lam_x"]).ravel(), S.stats())


def adapter(name: str):
    cls = get_solver(name)
    ok, why = cls.available()
    if not ok:
        pytest.skip(f"{name} unavailable: {why}")
    return cls()


# ------------------------------------------------------------------------------ registry, sizes
def test_registered_in_family_traj() -> None:
    names = problem_names()
    for p in PROBLEMS:
        assert p in names
        spec = get_problem_spec(p)
        assert spec.family == "traj" and "N" in spec.params and "T" in spec.params


def test_contact_parameters_are_checked() -> None:
    with pytest.raises(BadInput, match="even"):
        build_problem("arm-two-walls:N=7")
    with pytest.raises(BadInput, match="not in"):
        build_problem("arm-pick-place:robot=panda")
    with pytest.raises(BadInput, match="not in"):
        build_problem("arm-two-walls:friction=coulomb")


@pytest.mark.parametrize("pid,sizes", [
    ("block-1d", (60, 40, 0)),
    ("cartpole-swingup", (250, 250, 0)),
    ("arm-reach", (420, 276, 0)),
    ("arm-two-walls", (482, 397, 62)),
    ("arm-two-walls:friction=noslip", (482, 521, 62)),
    ("arm-pick-place", (451, 337, 31)),
    ("arm-pick-place:friction=noslip", (451, 399, 31)),
])
def test_default_sizes(pid: str, sizes: tuple[int, int, int]) -> None:
    """The sizes docs/collocation.md quotes (about 500 variables for the contact motions)."""
    nlp = build_problem(pid)
    assert (nlp.n, nlp.m, nlp.meta.n_comp) == sizes


def test_initial_guess_is_the_robot_held_at_its_start() -> None:
    nlp = build_problem("arm-two-walls")
    d = nlp.definition
    lay = layout_of(d)
    C = lay.coefficients(nlp.x0)
    q_start = np.asarray(d.info["q_start"])
    assert np.allclose(C[:, 0, :], q_start) and np.all(C[:, 1:, :] == 0)
    assert np.all(nlp.x0[d.var_blocks["u"]] == 0)
    w = nlp.x0[d.var_blocks["w"]]
    fixed = nlp.lbx[d.var_blocks["w"]] == nlp.ubx[d.var_blocks["w"]]
    assert np.all(w[~fixed] == 0) and np.all(w[fixed] == d.info["force"])
    assert fixed.sum() == 2  # wall 1 at T/2, wall 2 at T


# ------------------------------------------------------------------------------ derivatives
@pytest.mark.parametrize("pid", [
    "block-1d:N=3", "cartpole-swingup:N=4", "cartpole-swingup:N=3,poly=lagrange",
    "arm-reach:N=2", "arm-reach:N=2,robot=panda,poly=chebyshev", "arm-two-walls:N=2",
    "arm-two-walls:N=2,friction=noslip", "arm-pick-place:N=2,friction=noslip",
    "arm-pick-place:N=2,poly=lagrange",
    "quadruped-walk:N=2", "quadruped-walk:N=2,friction=cone,periodic=1",
    "quadruped-walk:N=2,ratios=1,noslip_rows=0",
])
def test_finite_differences(pid: str) -> None:
    nlp = build_problem(pid)
    x = nlp.random_start(3)
    errs = finite_difference_check(nlp, x)
    assert max(errs.values()) < 1e-5, errs


# ------------------------------------------------------------------------------ optima
def test_block_optimum_registered() -> None:
    nlp = build_problem("block-1d:N=4,T=2.0")
    x, lg, lx, st = ipopt(nlp)
    assert nlp.meta.f_best == pytest.approx(1.5)
    assert nlp.f_raw(x) == pytest.approx(1.5, rel=1e-9)


@pytest.mark.parametrize("pid", ["block-1d:N=3", "cartpole-swingup:N=10", "arm-reach:N=4",
                                 "arm-reach:N=3,robot=panda"])
def test_ipopt_and_slsqp_agree(pid: str) -> None:
    nlp = build_problem(pid)
    res = {}
    for name, opts in (("casadi-ipopt", {"tol": 1e-10}), ("slsqp", {"tol": 1e-12})):
        r = adapter(name).solve(nlp, nlp.x0, options=opts)
        v = verify(nlp, r.x, r.lam_g, r.lam_x)
        assert v.verified, (name, v.reason)
        res[name] = r.f
    assert res["slsqp"] == pytest.approx(res["casadi-ipopt"], rel=1e-6)


@pytest.mark.parametrize("pid", ["block-1d:N=3", "cartpole-swingup:N=10", "arm-reach:N=4"])
def test_al_agrees_with_ipopt(pid: str) -> None:
    nlp = build_problem(pid)
    r = adapter("al").solve(nlp, nlp.x0)
    assert verify(nlp, r.x, r.lam_g, r.lam_x).verified
    x, *_ = ipopt(nlp)
    assert r.f == pytest.approx(nlp.f_raw(x), rel=1e-6)


def test_cartpole_converges_to_kellys_optimum() -> None:
    """J(N) approaches the continuous optimum of Kelly's branch (his trapezoidal N = 50 gives
    59.15); the cubic collocation is within 3e-4 at N = 25 and 2e-5 at N = 50."""
    Js = {}
    for N in (25, 50):
        for poly in ("standard", "lagrange"):
            nlp = build_problem(f"cartpole-swingup:N={N},poly={poly}")
            x, lg, lx, st = ipopt(nlp)
            assert st["success"] and verify(nlp, x, lg, lx).verified
            Js[N, poly] = nlp.f_raw(x)
        assert Js[N, "standard"] == pytest.approx(Js[N, "lagrange"], rel=1e-9)
    assert abs(Js[25, "standard"] / CARTPOLE_LIMIT - 1) < 3e-4
    assert abs(Js[50, "standard"] / CARTPOLE_LIMIT - 1) < 2e-5


@pytest.mark.slow
def test_cartpole_fine_grid_and_slsqp() -> None:
    nlp = build_problem("cartpole-swingup:N=100")
    x, *_ = ipopt(nlp)
    assert abs(nlp.f_raw(x) / CARTPOLE_LIMIT - 1) < 2e-6
    nlp = build_problem("cartpole-swingup")
    xi, *_ = ipopt(nlp)
    r = adapter("slsqp").solve(nlp, nlp.x0, options={"tol": 1e-12})
    assert r.f == pytest.approx(nlp.f_raw(xi), rel=1e-6)


# ------------------------------------------------------------------------------ contacts
def check_contacts(nlp: NLP, x: np.ndarray) -> None:
    """Contact made with the prescribed force exactly at the prescribed times, nowhere inside
    the walls, force only where in contact; no sliding under load with friction=noslip."""
    d = nlp.definition
    tr = trajectory_from_solution(d, x)
    F = d.info["force"]
    assert nlp.comp_residual(x) <= 1e-6
    for name, times in d.info["contact_times"].items():
        for t in np.atleast_1d(times):
            p = int(np.argmin(np.abs(tr["t_points"] - t)))
            assert abs(tr["t_points"][p] - t) < 1e-12
            assert tr["forces"][name][p] == pytest.approx(F)
            assert abs(tr["distance"][name][p]) < 1e-6
        assert np.all(tr["distance"][name] > -1e-6)
        assert np.all(tr["forces"][name] > -1e-6)
    if d.info["friction"] == "noslip":
        from robobench.problems.robots import load_robot

        robot = load_robot(d.info["robot"])
        qs = ca.SX.sym("q", robot.nq)
        J = ca.Function("J", [qs], [ca.jacobian(robot.frame_position(robot.end_effector)(qs),
                                                qs)])
        for c in tr["contacts"]:
            n = np.asarray(c["normal"])
            for p in np.flatnonzero(tr["forces"][c["name"]] > 1e-3):
                v = np.asarray(J(tr["q_points"][p])) @ tr["qd_points"][p]
                assert np.linalg.norm(v - (v @ n) * n) < 1e-6, (c["name"], p)


@pytest.mark.parametrize("friction", ["none", "noslip"])
def test_two_walls_ipopt_makes_both_contacts(friction: str) -> None:
    nlp = build_problem(f"arm-two-walls:friction={friction}")
    x, lg, lx, st = ipopt(nlp)
    v = verify(nlp, x, lg, lx)
    assert v.verified, v.reason
    check_contacts(nlp, x)


@pytest.mark.parametrize("friction", ["none", "noslip"])
def test_pick_place_ipopt_makes_both_contacts(friction: str) -> None:
    """product-eq is hard for Ipopt here (about 1300 iterations without friction: the study's
    point); without friction it converges and verifies. With no-slip friction Ipopt stops
    "acceptable" at f = 0.863073 (AL reaches 0.863045) with multipliers up to 2.6e5 and a
    stationarity residual of 1.2e-4: verified only while the scale could grow with the
    multipliers (issue 10); under the capped scale and the 1e-4 absolute bound it is not."""
    nlp = build_problem(f"arm-pick-place:friction={friction}")
    x, lg, lx, st = ipopt(nlp)
    v = verify(nlp, x, lg, lx)
    if friction == "noslip" and st["return_status"] == "Solved_To_Acceptable_Level":
        assert not v.verified and v.reason.startswith("stationarity"), v.reason
        assert v.inf_pr < 1e-6 and v.mpcc_residual < 1e-6  # feasible, just not stationary
    else:
        assert v.verified, v.reason
    check_contacts(nlp, x)
    tr = trajectory_from_solution(nlp, x)
    assert np.max(tr["ee_pos"][:, 2]) > d_table(nlp) + 0.05  # it lifts
    assert np.allclose(tr["ee_pos"][-1, :2], nlp.definition.info["place"][:2], atol=1e-8)


def d_table(nlp: NLP) -> float:
    return float(nlp.definition.info["contacts"][0]["point"][2])


@pytest.mark.parametrize("friction", ["none", "noslip"])
def test_pick_place_al_makes_both_contacts(friction: str) -> None:
    nlp = build_problem(f"arm-pick-place:friction={friction}")
    r = adapter("al").solve(nlp, nlp.x0, options={"max_time": 60.0})
    v = verify(nlp, r.x, r.lam_g, r.lam_x)
    assert v.verified, v.reason
    check_contacts(nlp, r.x)
    # at least as good as Ipopt: with noslip Ipopt stops at 0.863073 ("acceptable", verified),
    # a point of the degenerate product-eq MPCC above the 0.863045 AL (and a product-ineq
    # Ipopt solve polished with product-eq) reach
    x, *_ = ipopt(nlp)
    assert r.f <= nlp.f_raw(x) * (1 + 1e-6)


# ------------------------------------------------------------------------------ plot data
def test_trajectory_from_solution_rebuilds_the_motion() -> None:
    nlp = build_problem("arm-two-walls:N=4")
    x = nlp.random_start(5)
    a = trajectory_from_solution("arm-two-walls:N=4", x)  # from the id alone
    b = trajectory_from_solution(nlp, x)
    for k in ("t", "q", "qd", "u", "ee_pos", "ee_points", "w_points"):
        assert np.array_equal(a[k], b[k])
    from robobench.problems.robots import load_robot

    robot = load_robot("lwr4")
    fk = robot.frame_position(robot.end_effector)
    i = 17
    assert np.allclose(a["ee_pos"][i], np.asarray(fk(a["q"][i])).ravel())
    # the distances are the H of the declared pairs, the forces their G
    G, H = nlp.comp_values(x)
    P = len(a["t_points"])
    assert np.allclose(G.reshape(P, 2), a["w_points"])
    assert np.allclose(H.reshape(P, 2), np.column_stack([a["distance"]["wall1"],
                                                         a["distance"]["wall2"]]))
    with pytest.raises(ValueError, match="entries"):
        trajectory_from_solution(nlp, x[:-1])


def test_disturb_moves_the_posture_reference() -> None:
    nlp = build_problem("arm-reach:N=2")
    other = nlp.disturb(0.1, seed=1)
    x = nlp.random_start(0)
    assert other.f_raw(x) != nlp.f_raw(x)
    assert np.array_equal(other.g_raw(x), nlp.g_raw(x))
