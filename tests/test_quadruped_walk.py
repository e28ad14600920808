"""quadruped-walk: registry, sizes, derivatives, kinematics, a small solve
(robobench/problems/quadruped_walk.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robobench.errors import BadInput
from robobench.problems import centroidal, gait
from robobench.problems.registry import build_problem, problem_definition, problem_tags


def test_registry_tags_and_default_size() -> None:
    assert set(problem_tags("quadruped-walk")) >= {"locomotion", "contact"}
    d = problem_definition("quadruped-walk")
    assert d.x.numel() == 4840 and d.comp_G.numel() == 160
    with pytest.raises(BadInput):
        problem_definition("quadruped-walk:friction=ice")
    with pytest.raises(BadInput):
        problem_definition("quadruped-walk:N=2,contacts=1111.0000")


def test_no_grid_rows_at_the_fixed_ends(monkeypatch) -> None:
    """A non-periodic walk has no grid-point foot rows at t = 0 and T, where its state is
    fixed (the rows would be constant, or dependent on the terminal rows): 5 rows per foot at
    each end fewer than with rows at every grid point; a periodic one has them everywhere."""
    from robobench.problems import quadruped_walk as Q

    def count(pid: str) -> int:
        return int(problem_definition(pid).g.numel())

    a, a_per = count("quadruped-walk:N=2"), count("quadruped-walk:N=2,periodic=1")
    a_rat = count("quadruped-walk:N=2,ratios=1")
    real = Q._grid_rows
    monkeypatch.setattr(Q, "_grid_rows", lambda m, ratios=False, ends=(): real(m, ratios))
    # (another d: the registry caches definitions by id)
    assert count("quadruped-walk:N=2,d=0.31") - a == 2 * 4 * 5
    assert count("quadruped-walk:N=2,d=0.31,ratios=1") - a_rat == 2 * 4 * 3
    assert count("quadruped-walk:N=2,d=0.31,periodic=1") == a_per


def test_noslip_rows_0_drops_exactly_the_products() -> None:
    """noslip_rows=0 leaves out the 2 rows per foot and collocation point f_n v_t = 0 and
    nothing else (the rows compared as values at a random point)."""
    from collections import Counter

    import casadi as ca

    a = problem_definition("quadruped-walk:N=2")
    b = problem_definition("quadruped-walk:N=2,noslip_rows=0")
    assert a.x.numel() == b.x.numel() and a.g.numel() - b.g.numel() == 2 * 4 * 2 * 2
    x = np.random.default_rng(0).uniform(a.start_lb, a.start_ub)
    ga, gb = (Counter(np.round(np.asarray(ca.Function("g", [d.x], [d.g])(x)).ravel(), 9))
              for d in (a, b))
    assert sum((ga - gb).values()) == 32 and not gb - ga


def test_ratios_sizes_and_start() -> None:
    """ratios=1: 8 speed ratios in [-1, 1] per collocation point, and 16 ratio controls per
    point (speed at the grid points, force); per foot and point 2 + 2 equalities instead of
    4 + 4 inequalities (clearance, friction), at the grid points h >= 0 and 2 equalities
    instead of 5 inequalities; the standing start (ratios 0) violates the same rows as with
    ratios=0."""
    import casadi as ca

    a = problem_definition("quadruped-walk:N=2")
    b = problem_definition("quadruped-walk:N=2,ratios=1")
    P, G = 2 * 2, 2 + 1 - 2  # collocation points, grid points with rows (not t = 0, T)
    assert b.x.numel() - a.x.numel() == 8 * P + 16 * P
    assert a.g.numel() - b.g.numel() == 2 * 2 * 4 * P + 2 * 4 * G
    assert int(np.sum(b.lbg == b.ubg)) - int(np.sum(a.lbg == a.ubg)) == (
        2 * 2 * 4 * P + 2 * 4 * G)
    s_box = (b.lbx == -1.0) & (b.ubx == 1.0)
    assert s_box.sum() == 24 * P

    def violated(d):  # the start is infeasible only in the task rows (standing at d)
        g0 = np.asarray(ca.Function("g", [d.x], [d.g])(d.x0)).ravel()
        return np.sort(g0[(g0 < d.lbg - 1e-9) | (g0 > d.ubg + 1e-9)])

    assert violated(a).size > 0
    np.testing.assert_array_equal(violated(a), violated(b))


def test_feet_and_com_match_pinocchio() -> None:
    cm = centroidal.model()
    model = cm.robot.model
    data = model.createData()
    for seed in range(4):
        q = cm.robot.random_configuration(seed, margin=0.1)
        pin.framesForwardKinematics(model, data, q)
        ref = np.array([data.oMf[model.getFrameId(f)].translation for f in cm.robot.feet]).T
        np.testing.assert_allclose(np.asarray(cm.feet(q)), ref, atol=1e-10)
        np.testing.assert_allclose(np.asarray(cm.com(q)).ravel(),
                                   pin.centerOfMass(model, data, q), atol=1e-10)


def test_start_stands_still_and_is_consistent() -> None:
    """The default start satisfies the dynamics and coupling rows (standing, weight shared)."""
    d = problem_definition("quadruped-walk:N=4")
    fa = gait.feet_along(d, d.x0)
    assert fa["defect"] < 1e-12 and fa["coupling"] < 1e-12
    np.testing.assert_allclose(fa["height"], 0.0, atol=1e-9)
    np.testing.assert_allclose(fa["force"][:, :, 2].sum(axis=1), 1.0)
    assert fa["force"][:, :, 2].min() > 0.15


def test_prescribed_schedule_fixes_swing_forces() -> None:
    sched = ".".join(["1" * 4, "1100", "0011", "1111"])
    d = problem_definition(f"quadruped-walk:N=2,contacts={sched}")
    assert d.comp_G is None or d.comp_G.numel() == 0
    fa = gait.feet_along(d, d.x0)
    assert fa["force"][2, 1, 2] == 0.0 and fa["force"][0, 1, 2] > 0.15


def test_problem_metrics_hook() -> None:
    import json

    nlp = build_problem("quadruped-walk:N=2")
    m = json.loads(gait.problem_metrics(nlp, nlp.x0, True))
    assert m["lift_offs"] == [0, 0, 0, 0] and not m["gait"] and m["gait_class"] == "none"
    assert len(m["stance"]) == 4 and all(all(s) for s in m["stance"])
    assert gait.problem_metrics(build_problem("block-1d"), np.zeros(60), True) is None
    assert gait.problem_metrics(nlp, np.full(nlp.n, np.nan), True) is None


def test_small_instance_solved_by_ipopt_stores_its_metrics(tmp_path) -> None:
    """Standing in place with the prescribed all-stance schedule (d = 0, N = 2, no pairs), run
    by the harness: Ipopt converges to a verified point that satisfies the model (dynamics
    defect, coupling) and keeps every foot on the ground, and the row's ``problem_metrics``
    column holds the gait metrics of the stored x. (With the pairs, product-eq, Ipopt
    declares even this instance locally infeasible from its feasible start:
    docs/locomotion.md.)"""
    import json

    from robobench.bench.runner import execute_plan
    from robobench.bench.spec import RunSpec
    from robobench.bench.store import Store

    pid = "quadruped-walk:N=2,d=0.0,contacts=1111.1111.1111.1111"
    store = Store(tmp_path)
    execute_plan([RunSpec("test", pid, "ipopt", {}, "product-eq", "reference", 0,
                          timeout=240.0)], store)
    r = store.runs(heavy=True).iloc[0]
    assert r["status"] in ("converged", "acceptable") and r["solved"], r["verify_reason"]
    m = json.loads(r["problem_metrics"])
    assert m["defect"] < 1e-6 and m["coupling"] < 1e-6 and m["penetration"] < 1e-6
    assert m["lift_offs"] == [0, 0, 0, 0] and m["slip"] < 1e-6 and not m["gait"]
    again = gait.metrics_from_solution(problem_definition(pid), np.asarray(r["x"]), True)
    assert m["stance"] == again["stance"] and m["duty_factor"] == again["duty_factor"]


@pytest.mark.parametrize("rows", ["", ",ratios=1,noslip_rows=0"])
def test_prescribed_equalities_have_full_row_rank_at_random_points(rows: str) -> None:
    """coupling=momentum (the default) drops com(q) = c at the collocation points: with
    h_lin / m = c' there too, c at the points is fixed twice, once by integrating the
    velocity rows; the rows are exactly dependent on the short horizon N = 3 (17 of 706, a
    prescribed walk) and nearly so at N = 10 (smallest singular value 1e-9 at the first
    collocation point), and Ipopt stalled on them (docs/locomotion.md). Without them, and
    without the no-slip products (0 = 0 at a prescribed swing point), the equality Jacobian
    on the free variables has full row rank."""
    import casadi as ca

    sched = "110111.101011.101011.110111"
    rng = np.random.default_rng(3)

    def deficit(coupling: str) -> int:
        d = problem_definition(f"quadruped-walk:N=3,contacts={sched}{rows},coupling={coupling}")
        eq, free = d.lbg == d.ubg, d.lbx < d.ubx
        x = np.clip(rng.uniform(d.start_lb - 0.3, d.start_ub + 0.3), d.lbx, d.ubx)
        J = np.asarray(ca.Function("J", [d.x], [ca.jacobian(d.g, d.x)])(x).full())[eq][:, free]
        s = np.linalg.svd(J, compute_uv=False)
        return int(J.shape[0] - np.sum(s > 1e-9 * s[0]))

    assert deficit("momentum") == 0
    if rows:  # v_t = K h s are equalities here: a stance foot's v_t = 0 joins the count
        assert deficit("full") > 0
