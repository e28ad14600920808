"""Tests of robobench's augmented Lagrangian solver ``al`` (robobench/solvers/al).

Every solution is checked by the solver-independent KKT verifier (robobench.kkt.verify) with the
multipliers the solver returns, for each inner solver.
"""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robobench.kkt import verify
from robobench.nlp import INF, NLP, ProblemDef
from robobench.problems import build_problem
from robobench.problems.classic import HS071_F, HS071_X, eq_qp_solution
from robobench.solvers import BadInput, Status, get_solver
from robobench.solvers.al import end_game
from robobench.solvers.al.inner_active import trs_dense, trs_more_sorensen, trs_sparse
from robobench.solvers.al.model import ALModel

INNER = ["newton", "tron", "active-set", "lbfgsb", "slsqp"]
OK = (Status.CONVERGED, Status.ACCEPTABLE)


def solve(nlp: NLP, x0: np.ndarray, **options: object):
    res = get_solver("al")().solve(nlp, x0, options=options)
    ver = verify(nlp, res.x, res.lam_g, res.lam_x)
    return res, ver


def assert_verified(res, ver) -> None:
    assert res.status in OK, res.message
    assert ver.verified, f"{ver.reason} ({res.message})"
    # the solver's own multipliers must pass, not only the verifier's least-squares ones
    assert ver.stationarity_source == "returned", ver.reason


# ------------------------------------------------------------------------------ classic set
@pytest.mark.parametrize("inner", INNER)
def test_eq_qp_exact_solution(inner: str) -> None:
    nlp = build_problem("eq-qp")
    res, ver = solve(nlp, nlp.x0, inner=inner)
    assert_verified(res, ver)
    xs, lam = eq_qp_solution()
    np.testing.assert_allclose(res.x, xs, atol=1e-6)
    np.testing.assert_allclose(res.lam_g, lam, atol=1e-6)


@pytest.mark.parametrize("inner", INNER)
def test_hs071(inner: str) -> None:
    nlp = build_problem("hs071")
    res, ver = solve(nlp, nlp.x0, inner=inner)
    assert_verified(res, ver)
    assert res.f == pytest.approx(HS071_F, abs=1e-6)
    np.testing.assert_allclose(res.x, HS071_X, atol=1e-5)
    # Ipopt's published multipliers, in the same sign convention (L = f + lam_g'g)
    np.testing.assert_allclose(res.lam_g, [-0.55229366, 0.16146857], atol=1e-5)
    # x1 = 1 at its lower bound: negative, Ipopt's z_L = 1.08787121
    assert res.lam_x[0] == pytest.approx(-1.08787121, abs=1e-5)


@pytest.mark.parametrize("inner", INNER)
def test_rosenbrock_box(inner: str) -> None:
    nlp = build_problem("rosenbrock-box")
    res, ver = solve(nlp, nlp.x0, inner=inner)
    assert_verified(res, ver)
    assert res.f == pytest.approx(0.25, abs=1e-6)
    np.testing.assert_allclose(res.x, [0.5, 0.25], atol=1e-5)
    assert res.lam_x[0] > 0 and res.lam_g.size == 0  # x1 <= 0.5 active: an upper bound


@pytest.mark.parametrize("inner", INNER)
def test_mpcc_toy_product_eq(inner: str) -> None:
    nlp = build_problem("mpcc-toy", "product-eq")
    res, ver = solve(nlp, np.array([0.8, 0.3]), inner=inner)
    assert_verified(res, ver)
    assert res.f == pytest.approx(1.0, abs=1e-6)
    assert min(np.abs(res.x - [1, 0]).max(), np.abs(res.x - [0, 1]).max()) < 1e-5
    assert nlp.comp_residual(res.x) < 1e-6


def test_acceptable_end_game_replaces_an_unverifiable_point(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Stopped after 8 outer iterations, al's point on mpcc-bard3 is 1.2e-5 infeasible with
    min(G, H) 2.4e-6; the tightened problem, started as before (unmapped multipliers, penalty
    10), also stops at max_iter but within acceptable_tol (a row side within 4e-7 of 0).
    That point, not the AL's, is returned. Started from the mapped multipliers at penalty
    1e4 (the default) the tightened problem converges, in fewer outer iterations."""
    nlp = build_problem("mpcc-bard3", "product-eq")
    raw, raw_ver = solve(nlp, nlp.x0, max_iter=8, comp_polish=False)
    assert raw.status == Status.MAX_ITER and not raw_ver.verified
    default, default_ver = solve(nlp, nlp.x0, max_iter=8)
    monkeypatch.setattr(end_game, "MAP_MULTIPLIERS", False)
    monkeypatch.setattr(end_game, "TIGHTENED_MU0", 0.0)
    res, ver = solve(nlp, nlp.x0, max_iter=8)
    assert res.solver_specific["polish"]["polish_status"] == "acceptable"
    assert res.status == Status.ACCEPTABLE and "end game" in res.message
    assert_verified(res, ver)  # with its own multipliers, mapped at the tightened point
    assert nlp.comp_residual(res.x) < 1e-6
    polished = default.solver_specific["polish"]
    assert polished["polish_status"] == "converged" and default.status == Status.CONVERGED
    assert polished["polish_iterations"] < res.solver_specific["polish"]["polish_iterations"]
    assert_verified(default, default_ver)


def test_acceptable_needs_the_nlps_own_rows_within_tolerance() -> None:
    """A steep row (Jacobian ~ 1e6) is scaled by ~1e-6: stopped after 4 outer iterations, al
    is within acceptable_tol on the scaled row (1.6e-7) but 0.32 away on the NLP's own, so the
    run is max_iter, not acceptable (it used to say acceptable)."""
    x = ca.SX.sym("x", 2)
    nlp = NLP(ProblemDef(name="steep", family="test", x=x,
                         f=(x[0] - 2) ** 2 + (x[1] - 1) ** 2 + x[0] ** 4,
                         g=1e6 * (x[0] * x[1] - 1), lbg=np.zeros(1), ubg=np.zeros(1),
                         lbx=-INF * np.ones(2), ubx=INF * np.ones(2), x0=np.array([2.0, 2.0])))
    res, ver = solve(nlp, nlp.x0, max_iter=4, kkt_newton="off")
    assert abs(float(nlp.g(res.x)[0])) > 1e-2
    assert res.status == Status.MAX_ITER, res.message
    assert not ver.verified
    done, done_ver = solve(nlp, nlp.x0, kkt_newton="off")
    assert_verified(done, done_ver)


def test_early_end_game_returns_the_tightened_point(monkeypatch: pytest.MonkeyPatch) -> None:
    """With every outer iteration counted as struggling, the end game is tried during the
    outer loop on mpcc-bard3, kept, and its point returned with mapped multipliers and the
    work of both runs; the outer loop stops there, before where it converges alone."""
    nlp = build_problem("mpcc-bard3", "product-eq")
    plain, _ = solve(nlp, nlp.x0, comp_early=False)
    monkeypatch.setattr(end_game, "INNER_DONE", ())
    res, ver = solve(nlp, nlp.x0)
    early = res.solver_specific["polish"]
    assert 1 <= early["early_outer"] < plain.iterations
    assert early["feas_at_try"] <= end_game.EARLY_RESIDUAL
    assert "end game" in res.message
    assert_verified(res, ver)
    assert res.inner_iterations > early["polish_iterations"]  # both runs' inner work
    assert res.f == pytest.approx(plain.f, rel=1e-6)


def test_failed_early_end_game_tries_leave_the_al_run_unchanged() -> None:
    """On mpcc-ralph1 with max_inner=5 the early tries fail (the limit is B-stationary): the
    run's iterations, point and multipliers are those of the run without tries (no failed
    try's point or work leaks into the result), and the tries are listed."""
    nlp = build_problem("mpcc-ralph1", "product-eq")
    plain, _ = solve(nlp, nlp.x0, max_inner=5, comp_early=False)
    res, _ = solve(nlp, nlp.x0, max_inner=5)
    tries = res.solver_specific["early_end_game"]
    assert len(tries) >= 1 and all(t["early_outer"] <= res.iterations for t in tries)
    assert (res.iterations, res.inner_iterations) == (plain.iterations, plain.inner_iterations)
    np.testing.assert_array_equal(res.x, plain.x)
    np.testing.assert_array_equal(res.lam_g, plain.lam_g)
    assert "early_end_game" not in plain.solver_specific


@pytest.mark.parametrize("problem", ["mpcc-bard3", "arm-two-walls:N=6,friction=noslip"])
def test_tightened_problem_starts_stationary_with_mapped_multipliers(problem: str) -> None:
    """At a verified solution of the product transcription, the AL's multipliers mapped onto
    the tightened problem (complementarity.tightened_multipliers: product rows to 0, a fixed
    row side ``G_k = 0`` gets ``nu_k H_k``) make that point stationary for the TNLP's
    augmented Lagrangian; passed on unmapped (as the end game did), the product rows'
    multipliers leave a projected gradient of order one."""
    from robobench.solvers.al import complementarity as comp
    from robobench.solvers.al.warm import initial_multipliers

    nlp = build_problem(problem, "product-eq")
    res, ver = solve(nlp, nlp.x0, comp_polish=False)
    assert_verified(res, ver)
    model = ALModel(nlp)
    sides = comp.side_values(nlp, model, res.x)
    branch = comp.identify(*sides)
    pg = {}
    with comp.Tightened(nlp, model, branch):
        x = model.project(res.x)
        for tag, lam_g in (("mapped", comp.tightened_multipliers(nlp, branch, res.lam_g,
                                                                  *sides)),
                           ("unmapped", res.lam_g)):
            lam, _ = initial_multipliers(model, x, lam_g, "primal-dual")
            model.set_multipliers(lam, 1e4)
            pg[tag] = model.pg_norm(x)
    assert pg["mapped"] < 1e-5 < 1e-2 < pg["unmapped"]


# ------------------------------------------------------------------------------ random QPs
def _random_qp(seed: int, n: int, m: int) -> tuple[NLP, np.ndarray]:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    Q = M @ M.T / n + 0.5 * np.eye(n)
    c = 2.0 * rng.standard_normal(n)
    A = rng.standard_normal((m, n))
    x_feas = rng.standard_normal(n)
    b = A @ x_feas
    kind = rng.integers(0, 4, n)  # 0 free, 1 lower, 2 upper, 3 both
    lbx = np.where((kind == 1) | (kind == 3), x_feas - rng.uniform(0.05, 1.0, n), -INF)
    ubx = np.where((kind == 2) | (kind == 3), x_feas + rng.uniform(0.05, 1.0, n), INF)
    x = ca.SX.sym("x", n)
    f = 0.5 * ca.mtimes([x.T, ca.DM(Q), x]) + ca.dot(ca.DM(c), x)
    g = ca.mtimes(ca.DM(A), x) if m else ca.SX(0, 1)
    d = ProblemDef(name=f"qp-{seed}", family="test", x=x, f=f, g=g, lbg=b, ubg=b, lbx=lbx,
                   ubx=ubx, x0=np.zeros(n))
    return NLP(d), _reference_qp(Q, c, A, b, lbx, ubx)


def _kkt_ok(Q, c, A, b, lbx, ubx, x, lam, lx, tol=1e-9) -> bool:
    stat = np.abs(Q @ x + c + A.T @ lam + lx).max()
    feas = max(np.abs(A @ x - b).max(initial=0.0), np.max(lbx - x), np.max(x - ubx))
    signs = np.all((lx <= tol) | (np.abs(x - ubx) <= tol)) and \
        np.all((lx >= -tol) | (np.abs(x - lbx) <= tol))
    return bool(stat <= tol and feas <= tol and signs)


def _reference_qp(Q, c, A, b, lbx, ubx) -> np.ndarray:
    """The exact minimiser: CasADi's active-set QP solver qrqp, checked against the KKT
    conditions; when that check fails, an enumeration of the bound active sets (n <= 8)."""
    n, m = Q.shape[0], A.shape[0]
    qp = ca.conic("ref", "qrqp", {"h": ca.DM(Q).sparsity(),
                                   "a": ca.DM.ones(m, n).sparsity()},
                  {"print_iter": False, "print_header": False, "print_info": False,
                   "error_on_fail": False})
    sol = qp(h=Q, g=c, a=A, lba=b, uba=b, lbx=lbx, ubx=ubx)
    x = np.asarray(sol["x"], float).ravel()
    if _kkt_ok(Q, c, A, b, lbx, ubx, x, np.asarray(sol["lam_a"], float).ravel(),
               np.asarray(sol["lam_x"], float).ravel()):
        return x
    import itertools

    choices = [[0] + ([1] if np.isfinite(lbx[i]) else []) + ([2] if np.isfinite(ubx[i]) else [])
               for i in range(n)]
    for combo in itertools.product(*choices):
        act = [i for i in range(n) if combo[i]]
        E = np.eye(n)[act]
        C = np.vstack([A, E])
        rhs = np.concatenate([b, [lbx[i] if combo[i] == 1 else ubx[i] for i in act]])
        k = C.shape[0]
        K = np.block([[Q, C.T], [C, np.zeros((k, k))]])
        try:
            z = np.linalg.solve(K, np.concatenate([-c, rhs]))
        except np.linalg.LinAlgError:
            continue
        x, mult = z[:n], z[n:]
        lx = np.zeros(n)
        lx[act] = mult[m:]
        if _kkt_ok(Q, c, A, b, lbx, ubx, x, mult[:m], lx):
            return x
    raise AssertionError("no reference solution found")


def _check_random_qp(inner: str, seed: int, n: int, m: int) -> None:
    m = min(m, n - 1) if n > 1 else 0
    nlp, x_ref = _random_qp(seed, n, m)
    x0 = np.clip(np.random.default_rng(seed + 1).standard_normal(n), nlp.lbx, nlp.ubx)
    res, ver = solve(nlp, x0, inner=inner)
    assert_verified(res, ver)
    np.testing.assert_allclose(res.x, x_ref, atol=1e-6)


_QP_ARGS = {"seed": st.integers(0, 2**31 - 1), "n": st.integers(1, 8), "m": st.integers(0, 3)}


@pytest.mark.parametrize("inner", ["tron", "active-set"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_QP_ARGS)
def test_random_convex_qp_matches_reference(inner: str, seed: int, n: int, m: int) -> None:
    """Newton inner solvers: any strictly convex QP with bounds and equalities, to 1e-6."""
    _check_random_qp(inner, seed, n, m)


@pytest.mark.parametrize("inner", ["lbfgsb", "slsqp"])
@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(**_QP_ARGS)
def test_random_convex_qp_first_order_inner(inner: str, seed: int, n: int, m: int) -> None:
    """First-order inner solvers on a fixed (derandomized) sample of random QPs: they pass on
    all but about 1 in 300 random QPs (see the xfail below), so a random sample would make the
    test flaky rather than informative."""
    _check_random_qp(inner, seed, n, m)


@pytest.mark.parametrize("inner", [
    # not strict: the failure is at round-off level, so it depends on the machine's BLAS
    # kernels (it failed on the CI machine of 2026-12-15 and passed here on 2026-12-21 with
    # the same scipy 1.17.1)
    pytest.param("lbfgsb", marks=pytest.mark.xfail(strict=False, reason=(
        "measured: pg stalls at ~7e-6, x error 1.5e-5 (> 1e-6): with mu = 1e5 the AL "
        "Hessian's condition ~1e6 puts the achievable decrease below the round-off of phi, "
        "so L-BFGS-B's line search ends ABNORMAL; 1 of 300 random QPs"))),
    # slsqp stalled on it too (x error 1.5e-5) before the default row scaling
    "slsqp", "tron", "active-set"])
def test_ill_conditioned_random_qp(inner: str) -> None:
    """The random QP (seed 189928853, n=6, m=3) where first-order inner solvers fall short."""
    _check_random_qp(inner, 189928853, 6, 3)


# ------------------------------------------------------------------------------ options
def test_default_multiplier_signs_and_counting() -> None:
    nlp = build_problem("hs071")
    res, ver = solve(nlp, nlp.x0)
    assert_verified(res, ver)
    # g1 = x1 x2 x3 x4 >= 25 is active at its lower bound: negative multiplier
    assert res.lam_g[0] < 0
    # each L_A gradient costs exactly one nlp.grad and one nlp.jac; no point twice
    c = res.counters
    assert c["n_grad"] == c["n_jac"] and c["n_f"] == c["n_g"] and c["n_hess"] <= c["n_grad"]
    assert res.iterations >= 1 and res.inner_iterations >= res.iterations - 1
    # the default inner solver factorizes (no CG): at least one factorization per inner
    # iteration, no CG iteration, and every step is counted in the trace
    assert res.cg_iterations == 0 and res.solver == "al"
    assert res.solver_specific["inner"] == "newton"
    assert res.solver_specific["factorizations"] >= res.inner_iterations
    # trace: one row per inner iteration plus the start, cumulative counters
    rows = res.trace
    assert len(rows) == res.inner_iterations + 1
    assert [r["iteration"] for r in rows] == list(range(len(rows)))
    assert all(a["n_grad"] <= b["n_grad"] for a, b in zip(rows, rows[1:], strict=False))
    assert {"mu", "outer", "inf_pr", "inf_du", "f", "time"} <= set(rows[0])
    sv, lv = get_solver("al").versions()
    assert sv.startswith("robobench-al ") and "scipy" in lv and "numpy" in lv
    # the run key's adapter digest covers the whole algorithm, not only the adapter module
    from robobench.solvers import adapter_sources
    from robobench.solvers.al import outer

    files = adapter_sources(get_solver("al"))
    assert Path(outer.__file__).resolve() in files
    assert re.fullmatch(r"robobench-al \S+", sv)


@pytest.mark.parametrize("precond", ["diag", "ichol"])
def test_tron_preconditioners(precond: str) -> None:
    for pid in ("hs071", "arm-ig"):
        nlp = build_problem(pid)
        res, ver = solve(nlp, nlp.x0, inner="tron", precond=precond, direct=False)
        assert_verified(res, ver)
        assert res.cg_iterations > 0


@pytest.mark.parametrize("inner,precond", [("newton", "none"), ("tron", "none"),
                                           ("tron", "diag"), ("tron", "ichol"),
                                           ("active-set", "none")])
def test_sparse_code_path(inner: str, precond: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Force the scipy.sparse model (CSR Jacobian/Hessian, spilu, SuperLU inertia) that the
    larger problems use, on small ones with known solutions."""
    import robobench.solvers.al.model as model_mod

    problems = ("hs071", "arm-ig", "eq-qp")
    f_dense = {pid: solve(build_problem(pid), build_problem(pid).x0)[0].f for pid in problems}
    monkeypatch.setattr(model_mod, "DENSE_MAX_N", 0)
    for pid in problems:
        nlp = build_problem(pid)
        assert not ALModel(nlp).dense
        res, ver = solve(nlp, nlp.x0, inner=inner, precond=precond)
        assert_verified(res, ver)
        assert res.f == pytest.approx(f_dense[pid], abs=1e-6)
        if inner == "tron":  # sparse direct steps (SuperLU inertia) or Steihaug CG
            assert res.cg_iterations > 0 or res.solver_specific["direct_steps"] > 0
            plain, ver = solve(nlp, nlp.x0, inner=inner, precond=precond, direct=False)
            assert_verified(plain, ver)
            assert plain.cg_iterations > 0 and plain.solver_specific["direct_steps"] == 0


@pytest.mark.parametrize("inner", ["tron", "active-set"])
def test_algencan_penalty_rule(inner: str) -> None:
    for pid in ("hs071", "eq-qp"):
        nlp = build_problem(pid)
        res, ver = solve(nlp, nlp.x0, penalty="algencan", inner=inner)
        assert_verified(res, ver)
        assert res.f == pytest.approx(nlp.meta.f_best, abs=1e-6)


def test_warm_starts() -> None:
    nlp = build_problem("arm-ig")
    al = get_solver("al")()
    cold = al.solve(nlp, nlp.x0)
    assert_verified(cold, verify(nlp, cold.x, cold.lam_g, cold.lam_x))
    # restarting at the solution with its multipliers (warm=auto -> primal-dual) is immediate
    same = al.solve(nlp, cold.x, lam_g0=cold.lam_g)
    assert same.solver_specific["warm"] == "primal-dual"
    assert same.status == Status.CONVERGED and same.counters["n_grad"] <= 2
    # primal-dual asked for without multipliers falls back to primal, and says so
    fallback = al.solve(nlp, cold.x, options={"warm": "primal-dual"})
    assert fallback.solver_specific["warm"] == "primal (no lam_g0 given)"
    # a disturbed cost: warm starts with multipliers need fewer gradients than primal ones
    # (measured with TRON, docs/al.md section 5; newton's runs take 8-9 gradients whatever
    # the start)
    other = nlp.disturb(0.01, seed=1)
    runs = {}
    for warm, lam in (("primal", None), ("primal-dual", cold.lam_g), ("lsq", None)):
        res = al.solve(other, cold.x, lam_g0=lam,
                       options={"warm": warm, "mu0": 1e3, "inner": "tron"})
        assert res.solver_specific["warm"] == warm
        assert_verified(res, verify(other, res.x, res.lam_g, res.lam_x))
        runs[warm] = res.counters["n_grad"]
    assert runs["primal-dual"] < runs["primal"] and runs["lsq"] < runs["primal"], runs


def test_lsq_multipliers_respect_signs() -> None:
    from robobench.solvers.al.warm import lsq_multipliers

    nlp = build_problem("hs071")
    cold, _ = solve(nlp, nlp.x0)
    lam = lsq_multipliers(ALModel(nlp), cold.x)
    np.testing.assert_allclose(lam, cold.lam_g, atol=1e-5)
    # at x0 = (1, 5, 5, 1) the inequality g1 = 25 is active at its lower bound only
    lam0 = lsq_multipliers(ALModel(nlp), nlp.x0)
    assert lam0[0] <= 0


def test_budgets_and_infeasibility() -> None:
    nlp = build_problem("hs071")
    # without the KKT Newton acceleration (which converges hs071 in the first outer
    # iteration, test_kkt_newton_acceleration) one outer iteration is not enough
    res, _ = solve(nlp, nlp.x0, max_iter=1, kkt_newton="off")
    assert res.status == Status.MAX_ITER and res.iterations == 1
    res, _ = solve(nlp, nlp.x0, max_inner=1, max_iter=2, kkt_newton="off")
    assert res.status == Status.MAX_ITER and res.inner_iterations <= 2
    res, _ = solve(nlp, nlp.x0, max_time=0.0)
    assert res.status == Status.TIME_LIMIT
    x = ca.SX.sym("x", 2)  # x1^2 + x2^2 = -1 has no solution
    bad = NLP(ProblemDef(name="infeasible", family="test", x=x, f=x[0] + x[1],
                         g=ca.sumsqr(x), lbg=np.array([-1.0]), ubg=np.array([-1.0]),
                         lbx=-INF * np.ones(2), ubx=INF * np.ones(2), x0=np.ones(2)))
    res, ver = solve(bad, bad.x0)
    assert res.status == Status.INFEASIBLE, res.message
    assert not ver.verified


def test_kkt_newton_acceleration() -> None:
    """Newton on the KKT system from the AL's point (kkt_newton.py) ends hs071 in its first
    outer iteration with a verified point, where the AL alone needs more; on cart-pole N = 25
    it removes the drift at the noise floor (docs/al.md section 13): converged, fewer
    gradients than without it."""
    nlp = build_problem("hs071")
    res, ver = solve(nlp, nlp.x0, max_iter=1)
    assert_verified(res, ver)
    assert res.status == Status.CONVERGED and res.iterations == 1
    assert res.solver_specific["kkt_newton_steps"] >= 1
    off, _ = solve(nlp, nlp.x0, kkt_newton="off")
    assert off.iterations > 1 and off.solver_specific["kkt_newton_attempts"] == 0
    cart = build_problem("cartpole-swingup")
    on, ver = solve(cart, cart.x0)
    assert_verified(on, ver)
    assert on.status == Status.CONVERGED
    base, _ = solve(cart, cart.x0, kkt_newton="off")
    assert on.counters["n_grad"] < base.counters["n_grad"]


def test_bad_options() -> None:
    nlp = build_problem("eq-qp")
    with pytest.raises(BadInput):
        get_solver("al")().solve(nlp, nlp.x0, options={"inner": "gauss-newton"})
    with pytest.raises(BadInput):
        get_solver("al")().solve(nlp, nlp.x0, options={"inners": "tron"})


# ------------------------------------------------------------------------------ building blocks
def test_model_gradient_and_hessian_match_finite_differences() -> None:
    nlp = build_problem("hs071")
    model = ALModel(nlp)
    rng = np.random.default_rng(0)
    model.set_multipliers(rng.standard_normal(nlp.m), 7.0)
    x = np.array([1.3, 4.1, 3.9, 1.6])
    g = model.grad(x).copy()
    H = np.asarray(model.hess(x))
    h = 1e-6
    fd = np.array([(model.obj(x + h * e) - model.obj(x - h * e)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)
    fdh = np.array([(model.grad(x + h * e) - model.grad(x - h * e)) / (2 * h)
                    for e in np.eye(4)])
    np.testing.assert_allclose(H, fdh, rtol=1e-5, atol=1e-4)
    # the cache: asking again at the same point does not evaluate again, a trial point in
    # between does not evict the anchor, and a change of (lam, mu) re-evaluates nothing
    model.hess(x)
    before = nlp.counters.as_dict()
    model.obj(x + 0.1)
    after_trial = nlp.counters.as_dict()
    model.obj(x), model.grad(x), model.hess(x)
    assert nlp.counters.as_dict() == after_trial
    assert after_trial["n_f"] == before["n_f"] + 1 and after_trial["n_grad"] == before["n_grad"]
    model.set_multipliers(np.zeros(nlp.m), 100.0)
    model.obj(x), model.grad(x)
    assert nlp.counters.as_dict() == after_trial


def test_model_reduction_and_linearized_multipliers() -> None:
    nlp = build_problem("hs071")
    model = ALModel(nlp)
    rng = np.random.default_rng(1)
    model.set_multipliers(rng.standard_normal(nlp.m), 50.0)
    x = np.array([1.3, 4.1, 3.9, 1.6])
    d = 1e-3 * rng.standard_normal(4)
    # the term-by-term reduction is phi(x) - phi(x + d)
    assert model.reduction(x, x + d) == pytest.approx(model.obj(x) - model.obj(x + d),
                                                      rel=1e-9, abs=1e-12)
    # at d = 0 the linearized estimate is the primal one, lam - mu r(x), and the Hessian
    # built with it is the exact generalized Hessian
    y0 = model.linearized_multipliers(x, np.zeros(4))
    lam_g, _ = model.nlp_multipliers(x)
    np.testing.assert_allclose(y0, -lam_g, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(model.hess(x, y0)), np.asarray(model.hess(x)),
                               rtol=1e-12, atol=1e-12)
    # the linearization error of c is O(||d||^2): the two estimates differ by mu O(||d||^2)
    model.grad(x)
    y1 = model.linearized_multipliers(x, d)
    model.grad(x + d)
    lam_g1, _ = model.nlp_multipliers(x + d)
    assert np.abs(y1 + lam_g1).max() < 50.0 * 100 * float(d @ d)


@pytest.mark.parametrize("hessian", ["pd", "primal"])
def test_hessian_options(hessian: str) -> None:
    for pid in ("hs071", "arm-ig", "eq-qp"):
        nlp = build_problem(pid)
        res, ver = solve(nlp, nlp.x0, hessian=hessian)
        assert_verified(res, ver)
        if nlp.meta.f_best is not None:
            assert res.f == pytest.approx(nlp.meta.f_best, abs=1e-6)


# ------------------------------------------------------------------------------ trajectories
def test_contact_problem_noslip_converges() -> None:
    """The study's Motion 1 with no-slip contacts (complementarity, product-eq), N = 6."""
    nlp = build_problem("arm-two-walls:N=6,friction=noslip")
    res, ver = solve(nlp, nlp.x0)
    assert_verified(res, ver)
    assert res.status == Status.CONVERGED, res.message
    assert nlp.comp_residual(res.x) < 1e-6
    assert res.inner_iterations < 300


def test_cartpole_swingup_n10_algencan_ichol() -> None:
    """Kelly's cart-pole (N = 10) from the reference start: ALGENCAN's rule (small initial
    penalty, multipliers updated every outer iteration) with TRON preconditioned by the
    shifted Cholesky factor (docs/al.md, section 9)."""
    nlp = build_problem("cartpole-swingup:N=10")
    res, ver = solve(nlp, nlp.x0, penalty="algencan", precond="ichol", max_time=20)
    assert_verified(res, ver)
    assert 50 < res.f < 60  # Kelly's branch (J = 55.2 at N = 10)


def test_cartpole_swingup_n10_defaults() -> None:
    """Kelly's cart-pole (N = 10) from the reference start with the default options. It
    needs the row scaling (docs/al.md, sections 1 and 9): unscaled, the first subproblems end
    far from feasible and the run ends infeasible."""
    nlp = build_problem("cartpole-swingup:N=10")
    res, ver = solve(nlp, nlp.x0, max_time=20)
    assert_verified(res, ver)
    assert res.status == Status.CONVERGED, res.message
    assert 50 < res.f < 60


def test_row_scaling_maps_multipliers_back() -> None:
    """scaling=rows works on D c(x); the returned multipliers are the unscaled NLP's."""
    nlp = build_problem("cartpole-swingup:N=10")
    J = nlp.jac(nlp.x0).toarray()
    d = 1.0 / np.maximum(1.0, np.abs(J).max(axis=1))
    nlp.counters.reset()
    model = ALModel(nlp)
    model.set_scaling(nlp.x0, "rows")
    assert np.allclose(model.dg, d) and d.min() < 0.1  # the defect rows are steep
    assert nlp.counters.n_jac == 1
    _, Js, c = model.derivatives(nlp.x0)
    assert nlp.counters.n_jac == 1  # the scaled point stays cached
    assert np.allclose(Js, d[:, None] * J) and np.allclose(c, d * nlp.g(nlp.x0))
    lam_g = np.linspace(-1.0, 1.0, nlp.m)
    assert np.allclose(model.model_multipliers(lam_g), -lam_g / d)
    for pid in ("hs071", "arm-ig"):
        nlp = build_problem(pid)
        a, va = solve(nlp, nlp.x0, scaling="rows")
        b, vb = solve(nlp, nlp.x0, scaling="none")
        assert_verified(a, va)
        assert_verified(b, vb)
        assert a.f == pytest.approx(b.f, abs=1e-6)
        assert np.allclose(a.lam_g, b.lam_g, atol=1e-4)


@pytest.mark.parametrize("seed", range(6))
def test_trust_region_subproblem_solvers(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 6
    M = rng.standard_normal((n, n))
    H = (M + M.T) / 2 + (3.0 if seed % 2 else -1.0) * np.eye(n)
    g = rng.standard_normal(n)
    delta = 0.5
    d, _ = trs_dense(H, g, delta)
    ds, _ = trs_sparse(sp.csr_matrix(H), g, delta, rtol=1e-8, maxit=200)
    dm, _ = trs_more_sorensen(H, g, delta, rtol=1e-8, maxit=200)
    q = lambda v: g @ v + 0.5 * v @ H @ v  # noqa: E731
    assert np.linalg.norm(d) <= delta * (1 + 1e-8)
    # global optimality on the ball: no random feasible point is better
    for _ in range(200):
        v = rng.standard_normal(n)
        v *= delta * rng.random() ** (1 / n) / np.linalg.norm(v)
        assert q(d) <= q(v) + 1e-10
    assert q(ds) == pytest.approx(q(d), abs=1e-6)
    assert q(dm) == pytest.approx(q(d), abs=1e-6)
    assert np.linalg.norm(ds) <= delta * (1 + 1e-8) and np.linalg.norm(dm) <= delta * (1 + 1e-8)


# ------------------------------------------------------------------------------ newton inner
def _sparse_model_point(pid: str, mu: float, seed: int = 0) -> tuple[NLP, ALModel, np.ndarray]:
    nlp = build_problem(pid)
    model = ALModel(nlp, dense=False)
    rng = np.random.default_rng(seed)
    x = model.project(nlp.x0 + 0.01 * rng.standard_normal(nlp.n))
    model.set_multipliers(rng.standard_normal(nlp.m), mu)
    return nlp, model, x


@pytest.mark.parametrize("mu", [10.0, 1e6])
def test_augmented_system_inertia_and_step(mu: float) -> None:
    """The quasi-definite augmented system (augmented.py) gives the inertia of the reduced
    Newton matrix H_FF + mu J_AF'J_AF and its step, checked against a dense eigen/solve."""
    from robobench.solvers.al.augmented import AugmentedSystem

    nlp, model, x = _sparse_model_point("cartpole-swingup:N=10", mu)
    g = model.grad(x)
    free = np.ones(nlp.n, bool)
    free[:7] = False
    aug = AugmentedSystem(nlp.n, nlp.m, nlp.hess_rows, nlp.hess_cols, nlp.jac_rows,
                          nlp.jac_cols)
    hv, jv, active = model.kkt_values(x)
    idx = np.flatnonzero(free)
    B = model.hess(x).toarray()[np.ix_(idx, idx)]
    lmin = float(np.linalg.eigvalsh(B)[0])
    assert lmin < 0  # random multipliers: indefinite
    K = aug.matrix(hv, jv, free, active, mu, 1e-9)
    assert not aug.factorize(K)  # wrong inertia is detected
    shift = -lmin + 1.0
    K = aug.matrix(hv, jv, free, active, mu, shift)
    assert aug.factorize(K)
    rhs = np.concatenate([np.where(free, -g, 0.0), np.zeros(nlp.m)])
    d = aug.solve(K, rhs)[:nlp.n]
    ref = np.linalg.solve(B + shift * np.eye(idx.size), -g[idx])
    np.testing.assert_allclose(d[idx], ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    assert np.all(d[~free] == 0.0)


def test_newton_step_models_the_rows_it_switches_on(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows inactive at x whose kink the Newton step crosses (x_i <= 0 from x_i = -1e-3,
    pulled to 1) enter the step's model (inner_newton ``_across_kinks``): the first step is
    the subproblem's minimiser, taken in full. With the rows left out of the model the step
    jumps to x = 1, where phi has risen by mu/2 per row, and the search halves it about ten
    times."""
    from robobench.solvers.al import inner_newton

    n, m = 200, 100  # sparse model: the augmented system
    x = ca.SX.sym("x", n)
    nlp = NLP(ProblemDef(name="kinks", family="test", x=x,
                         f=0.5 * ca.sumsqr(x - 1) + 0.1 * ca.sumsqr(x[1:] - x[:-1]),
                         g=x[:m], lbg=-INF * np.ones(m), ubg=np.zeros(m),
                         lbx=-INF * np.ones(n), ubx=INF * np.ones(n),
                         x0=-1e-3 * np.ones(n)))
    assert not ALModel(nlp).dense
    res, ver = solve(nlp, nlp.x0)
    assert_verified(res, ver)
    assert res.solver_specific["kink_rows"] == m
    assert res.inner_iterations == 1 and res.counters["n_f"] <= 5
    monkeypatch.setattr(inner_newton.NewtonInner, "KINK_ROUNDS", 0)
    plain, ver = solve(nlp, nlp.x0)
    assert_verified(plain, ver)
    assert plain.solver_specific["kink_rows"] == 0
    assert plain.counters["n_f"] >= 4 * res.counters["n_f"]


@pytest.mark.parametrize("pairs", [5, 100])  # dense reduced matrix / sparse augmented system
def test_newton_free_step_answers_the_binding_move(monkeypatch: pytest.MonkeyPatch,
                                                   pairs: int) -> None:
    """Pairs ``a >= 0, b`` with ``f = K/2 (a - b)^2 + 1/2 (b + 1)^2`` from ``a = 9e-4, b = 0``:
    ``a`` is binding (within eps of its bound, pushed onto it), the stiff coupling ``K = 1e6``
    ties ``b`` to it. The free step computed from where ``a`` lands (inner_newton
    ``_coupled_step``) is the minimiser ``a = 0, b = -1/(K+1)``, taken in one inner
    iteration; Bertsekas' step keeps ``b`` near ``a``'s old value, phi rises (by ~K/2 9e-4^2
    per pair) and the search has to cut it."""
    from robobench.solvers.al import inner_newton

    big = 1e6
    z = ca.SX.sym("z", 2 * pairs)
    a, b = z[0::2], z[1::2]
    lbx = np.tile([0.0, -INF], pairs)
    nlp = NLP(ProblemDef(name="binding", family="test", x=z,
                         f=0.5 * big * ca.sumsqr(a - b) + 0.5 * ca.sumsqr(b + 1),
                         g=b, lbg=-INF * np.ones(pairs), ubg=10.0 * np.ones(pairs),
                         lbx=lbx, ubx=INF * np.ones(2 * pairs),
                         x0=np.tile([9e-4, 0.0], pairs)))
    assert ALModel(nlp).dense == (2 * pairs <= 150)
    res, ver = solve(nlp, nlp.x0)
    assert_verified(res, ver)
    np.testing.assert_allclose(res.x[1::2], -1 / (big + 1), rtol=1e-6)
    assert res.inner_iterations == 1 and res.solver_specific["uncoupled_steps"] == 0
    monkeypatch.setattr(inner_newton.NewtonInner, "COUPLED", False)
    plain, ver = solve(nlp, nlp.x0)
    assert_verified(plain, ver)
    assert plain.counters["n_f"] >= 3 * res.counters["n_f"]


def test_newton_inner_sparse_run_is_quiet_and_factorizes(capfd: pytest.CaptureFixture) -> None:
    """A sparse contact instance with the default inner solver: verified, one numeric
    factorization (or a few, with inertia corrections) per inner iteration, and nothing on
    the process's stderr (SuperLU/BLAS used to print "illegal value" lines there)."""
    nlp = build_problem("arm-two-walls:N=6,friction=noslip")
    assert not ALModel(nlp).dense
    res, ver = solve(nlp, nlp.x0)
    assert_verified(res, ver)
    ss = res.solver_specific
    assert res.inner_iterations <= ss["factorizations"] <= 3 * res.inner_iterations
    assert res.inner_iterations < 80
    out, err = capfd.readouterr()
    assert "illegal value" not in err and err.strip() == "", err[-500:]


def test_cartpole_swingup_n25_defaults() -> None:
    """Kelly's cart-pole at N = 25 from the reference start with the default options: the
    row the issue-11 study started from (TRON hit max_iter after 33 969 gradients)."""
    nlp = build_problem("cartpole-swingup:N=25")
    res, ver = solve(nlp, nlp.x0, max_time=60)
    assert_verified(res, ver)
    assert 50 < res.f < 60
    assert res.counters["n_grad"] < 2000
