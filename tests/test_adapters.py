"""Third-party solver adapters on problems with known optima.

What these tests pin down, per adapter: the solution and status on hs071, eq-qp and
rosenbrock-box; robobench's multiplier sign convention (stationarity grad f + J' lam_g + lam_x = 0
with the returned multipliers, and lam_x > 0 at the active upper bound of rosenbrock-box); that
counters are filled and plausible; status mapping of iteration and time limits; warm starts;
and that failures come back as Status.ERROR instead of exceptions. An adapter whose backend is
missing is skipped with its own reason.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robobench.kkt import Tolerances, stationarity, verify
from robobench.nlp import INF, NLP, ProblemDef, compile_nlp
from robobench.problems.classic import HS071_F, HS071_X, eq_qp_solution
from robobench.problems.registry import build_problem
from robobench.solvers import get_solver
from robobench.solvers.base import Result, Solver, Status

ADAPTERS = ["ipopt", "slsqp", "trust-constr", "casadi-ipopt", "casadi-sqpmethod", "casadi-uno",
            "casadi-alpaqa", "casadi-fatrop"]
#: adapters that return bound multipliers (SLSQP returns none: the KKT check fits them)
WITH_LAM_X = [a for a in ADAPTERS if a != "slsqp"]
#: hs071's multipliers (Ipopt, tol 1e-12), in robobench's sign convention
HS071_LAM_G = np.array([-0.55229366, 0.16146857])

#: trust-constr's stopping test checks the Lagrangian gradient with barrier multipliers but not
#: complementarity, so it stops with the barrier parameter around 1e-5 (a known trait of
#: scipy's interior-point variant, documented in docs/solvers.md): looser f and complementarity
REL_F = {"trust-constr": 1e-5}
TOL = {"trust-constr": Tolerances(complementarity=1e-4)}


def _solver(name: str) -> type[Solver]:
    cls = get_solver(name)
    ok, why = cls.available()
    if not ok:
        pytest.skip(f"{name}: {why}")
    return cls


def _solve(name: str, problem: str | NLP, **kw: object) -> tuple[NLP, Result]:
    nlp = build_problem(problem) if isinstance(problem, str) else problem
    x0 = kw.pop("x0", nlp.x0)
    lam_g0 = kw.pop("lam_g0", None)
    lam_x0 = kw.pop("lam_x0", None)
    res = _solver(name)().solve(nlp, x0, lam_g0, lam_x0, options=kw)  # type: ignore[arg-type]
    return nlp, res


def _stationarity(nlp: NLP, res: Result) -> float:
    assert res.lam_g is not None and res.lam_x is not None
    return stationarity(nlp, res.x, res.lam_g, res.lam_x)


@pytest.mark.parametrize("name", ADAPTERS)
def test_available_and_versions(name: str) -> None:
    """available() is a (bool, one-line reason) pair; an available adapter names its versions."""
    cls = get_solver(name)
    ok, why = cls.available()
    assert isinstance(ok, bool) and isinstance(why, str) and "\n" not in why
    if not ok:
        pytest.skip(f"{name}: {why}")
    solver_v, lib_v = cls.versions()
    assert solver_v and lib_v


@pytest.mark.parametrize("name", ADAPTERS)
def test_hs071(name: str) -> None:
    nlp, res = _solve(name, "hs071")
    if name == "slsqp" and res.solver_specific.get("exit_mode") == 8:
        # SLSQP's line search at round-off ("positive directional derivative") at the
        # optimum under its default tol = 1e-12 depends on the BLAS kernels: seen with
        # OpenBLAS on one thread on an AMD EPYC (11 iterations, stationarity 8e-9), not on
        # the CI machine. Its point is what the checks below test.
        assert res.status == Status.ERROR
    else:
        assert res.status == Status.CONVERGED, res.message
    assert res.f == pytest.approx(HS071_F, rel=REL_F.get(name, 1e-6))
    np.testing.assert_allclose(res.x, HS071_X, atol=1e-4)
    assert verify(nlp, res.x, res.lam_g, res.lam_x, TOL.get(name, Tolerances())).verified
    # the active constraint g1 = x1 x2 x3 x4 >= 25 sits on its lower bound: lam_g[0] < 0
    assert res.lam_g is not None
    np.testing.assert_allclose(res.lam_g, HS071_LAM_G, atol=1e-4)
    assert res.solver == name and res.solver_version and res.library_version
    assert res.wall_time > 0


@pytest.mark.parametrize("name", WITH_LAM_X)
def test_hs071_stationarity_with_returned_multipliers(name: str) -> None:
    """grad f + J' lam_g + lam_x = 0 with the adapter's multipliers: the sign convention."""
    nlp, res = _solve(name, "hs071")
    assert _stationarity(nlp, res) < 1e-5
    assert res.lam_x is not None and res.lam_x[0] < 0  # x1 = 1 on its lower bound


@pytest.mark.parametrize("name", ADAPTERS)
def test_eq_qp_matches_closed_form(name: str) -> None:
    xs, lams = eq_qp_solution()
    nlp, res = _solve(name, "eq-qp")
    assert res.status == Status.CONVERGED, res.message
    np.testing.assert_allclose(res.x, xs, atol=1e-6)
    assert res.lam_g is not None
    np.testing.assert_allclose(res.lam_g, lams, atol=1e-6)
    assert verify(nlp, res.x, res.lam_g, res.lam_x).verified


@pytest.mark.parametrize("name", ADAPTERS)
def test_rosenbrock_box_active_upper_bound(name: str) -> None:
    nlp, res = _solve(name, "rosenbrock-box")
    assert res.status == Status.CONVERGED, res.message
    np.testing.assert_allclose(res.x, [0.5, 0.25], atol=1e-5)
    v = verify(nlp, res.x, res.lam_g, res.lam_x, TOL.get(name, Tolerances()))
    assert v.verified, v.reason
    if name in WITH_LAM_X:
        assert res.lam_x is not None
        assert res.lam_x[0] == pytest.approx(1.0, abs=1e-4)  # > 0: upper bound x1 <= 0.5
        assert _stationarity(nlp, res) < 1e-5
    else:  # no bound multipliers returned: the verifier's fit must find the same sign
        assert res.lam_x is None and v.stationarity_source == "lsq"
        assert v.lam_x is not None and v.lam_x[0] > 0


@pytest.mark.parametrize("name", WITH_LAM_X)
def test_fixed_variable_multiplier(name: str) -> None:
    """A fixed variable (lbx == ubx) gets a multiplier: Ipopt 3.11 drops it, the adapter must
    recover it, so stationarity holds with the returned multipliers."""
    x = ca.SX.sym("x", 3)
    d = ProblemDef(name="fixed-var", family="classic", x=x,
                   f=(x[0] - 1) ** 2 + (x[1] - 2) ** 2 + x[0] * x[1] + x[2] ** 2,
                   g=x[0] + x[1] + x[2], lbg=np.array([0.0]), ubg=np.array([INF]),
                   lbx=np.array([-INF, 0.5, -INF]), ubx=np.array([INF, 0.5, INF]),
                   x0=np.array([0.0, 0.5, 0.0]))
    nlp, res = _solve(name, compile_nlp(d))
    assert res.status == Status.CONVERGED, res.message
    v = verify(nlp, res.x, res.lam_g, res.lam_x)
    assert v.verified and v.stationarity_source == "returned", v.reason
    assert res.lam_x is not None and res.lam_x[1] == pytest.approx(2.25, abs=1e-5)


_EVALUATORS = {"n_f": ("_f", "f_raw"), "n_grad": ("_grad", "grad_raw"), "n_g": ("_g", "g_raw"),
               "n_jac": ("_jac", "jac_raw"), "n_hess": ("_hess", "hess_lag_raw")}


def _tally_evaluations(nlp: NLP) -> dict[str, int]:
    """An independent count of the solver's evaluations: every call into the compiled
    functions is tallied at the function itself, and the uncounted ``*_raw`` evaluators (trace
    rows, adapters' bookkeeping) take theirs back, so what remains is what the solver asked
    for, counted without the Counters record."""
    tally = dict.fromkeys(_EVALUATORS, 0)
    for key, (fun, raw) in _EVALUATORS.items():
        inner, bound = getattr(nlp, fun), getattr(nlp, raw)

        def compiled(*a, _inner=inner, _k=key):
            tally[_k] += 1
            return _inner(*a)

        def uncounted(*a, _bound=bound, _k=key, **kw):
            tally[_k] -= 1
            return _bound(*a, **kw)

        setattr(nlp, fun, compiled)
        setattr(nlp, raw, uncounted)
    return tally


@pytest.mark.parametrize("name", ADAPTERS)
def test_counters_plausible(name: str) -> None:
    nlp = build_problem("hs071")
    tally = _tally_evaluations(nlp)
    _, res = _solve(name, nlp)
    c = res.counters
    assert set(c) == {"n_f", "n_grad", "n_g", "n_jac", "n_hess", "eval_time"}
    assert 0.0 < c["eval_time"] < res.wall_time  # evaluations are part of the solve, not all of it
    assert c["n_f"] >= 1 and c["n_grad"] >= 1 and c["n_g"] >= 1 and c["n_jac"] >= 1
    if res.counting == "nlp-counters":
        # the stored counts are the evaluations the solver really made
        assert {k: c[k] for k in _EVALUATORS} == tally
    else:
        assert name.startswith("casadi-") and res.counting == "plugin-stats"
        # plugins evaluate their own CasADi functions, never ours
        assert tally == dict.fromkeys(_EVALUATORS, 0)
        assert res.solver_specific["plugin_stats"]
    # SLSQP counts an iteration whose line search failed (exit mode 8 at round-off, which
    # hs071 reaches on some machines, see test_hs071) without a gradient for it
    slsqp_ls_failed = name == "slsqp" and res.solver_specific.get("exit_mode") == 8
    if name in ("ipopt", "casadi-ipopt", "casadi-sqpmethod", "casadi-uno", "casadi-fatrop",
                "slsqp") and not slsqp_ls_failed:
        assert c["n_grad"] >= res.iterations >= 1
    if name in ("ipopt", "casadi-ipopt", "casadi-fatrop", "trust-constr"):
        assert c["n_hess"] >= 1  # exact Hessians


def test_ipopt_and_casadi_ipopt_count_alike() -> None:
    """Same algorithm, same counts: cyipopt counts through the NLP, casadi-ipopt from stats."""
    _, a = _solve("ipopt", "hs071")
    _, b = _solve("casadi-ipopt", "hs071")
    assert a.iterations == b.iterations
    assert {k: v for k, v in a.counters.items() if k != "eval_time"} == \
        {k: v for k, v in b.counters.items() if k != "eval_time"}


@pytest.mark.parametrize("name", ADAPTERS)
def test_trace_rows(name: str) -> None:
    _, res = _solve(name, "hs071")
    if name in ("casadi-alpaqa", "casadi-fatrop"):
        assert res.trace == []  # these plugins call no iteration callback (documented)
        return
    assert res.trace
    keys = {"iteration", "f", "inf_pr", "inf_du", "n_grad", "time"}
    assert all(keys <= set(row) for row in res.trace)
    times = [row["time"] for row in res.trace]
    assert times == sorted(times)
    assert res.trace[-1]["f"] == pytest.approx(res.f, rel=1e-6)
    if res.counting == "nlp-counters":
        grads = [row["n_grad"] for row in res.trace]
        assert grads == sorted(grads) and grads[-1] <= res.counters["n_grad"]


@pytest.mark.parametrize("name", ADAPTERS)
def test_max_iter_maps_to_status(name: str) -> None:
    _, res = _solve(name, "hs071", max_iter=2)
    assert res.status == Status.MAX_ITER, res.message


@pytest.mark.parametrize("name", [a for a in ADAPTERS if a != "casadi-fatrop"])
def test_time_limit_maps_to_status(name: str) -> None:
    """Fatrop has no time limit (documented); everyone else stops and says so."""
    _, res = _solve(name, "hs071", max_time=1e-7)
    assert res.status == Status.TIME_LIMIT, res.message


@pytest.mark.parametrize("name", ["ipopt", "casadi-ipopt"])
def test_ipopt_primal_dual_warm_start(name: str) -> None:
    nlp, cold = _solve(name, "hs071")
    _, warm = _solve(name, nlp, x0=cold.x, lam_g0=cold.lam_g, lam_x0=cold.lam_x)
    assert warm.solver_specific["warm"] == "primal-dual"
    assert warm.status == Status.CONVERGED and warm.iterations <= 3
    assert warm.counters["n_grad"] < cold.counters["n_grad"]
    _, primal = _solve(name, nlp, x0=cold.x, warm="primal")
    assert primal.status == Status.CONVERGED and primal.iterations < cold.iterations
    _, ignored = _solve(name, nlp, x0=cold.x, lam_g0=cold.lam_g, lam_x0=cold.lam_x, warm="none")
    assert ignored.solver_specific["warm"] == "none"


def test_ipopt_warm_start_on_disturbed_problem() -> None:
    """The warm-start study's use: the d=0 solution restarts the disturbed problem."""
    nlp, cold = _solve("ipopt", "hs071")
    x = ca.SX.sym("x", 4)
    p = ca.SX.sym("p")
    d = ProblemDef(name="hs071-p", family="classic", x=x,
                   f=x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2] + p * x[1],
                   g=ca.vertcat(x[0] * x[1] * x[2] * x[3], ca.sumsqr(x)),
                   lbg=np.array([25.0, 40.0]), ubg=np.array([INF, 40.0]), lbx=np.ones(4),
                   ubx=5 * np.ones(4), x0=np.array([1.0, 5.0, 5.0, 1.0]), p=p, p0=np.zeros(1))
    base = compile_nlp(d)
    moved = base.disturb(0.05, seed=1)
    _, c = _solve("ipopt", moved)
    _, w = _solve("ipopt", moved, x0=cold.x, lam_g0=cold.lam_g, lam_x0=cold.lam_x)
    assert c.status == w.status == Status.CONVERGED
    assert w.f == pytest.approx(c.f, rel=1e-7)
    assert w.counters["n_grad"] < c.counters["n_grad"]


def test_sqpmethod_uses_given_multipliers() -> None:
    nlp, cold = _solve("casadi-sqpmethod", "hs071")
    _, warm = _solve("casadi-sqpmethod", nlp, x0=cold.x, lam_g0=cold.lam_g, lam_x0=cold.lam_x)
    assert warm.status == Status.CONVERGED and warm.iterations <= 1


@pytest.mark.parametrize("name", ["casadi-uno", "casadi-fatrop"])
def test_primal_only_plugins_downgrade_dual_warm_start(name: str) -> None:
    nlp, cold = _solve(name, "hs071")
    _, warm = _solve(name, nlp, x0=cold.x, lam_g0=cold.lam_g, lam_x0=cold.lam_x)
    assert not get_solver(name).accepts_duals
    assert warm.status == Status.CONVERGED and warm.solver_specific["warm"] != "primal-dual"


def test_uno_ipopt_preset() -> None:
    nlp, res = _solve("casadi-uno", "hs071", preset="ipopt")
    assert res.status == Status.CONVERGED
    assert res.counters["n_hess"] >= 1  # the interior-point preset uses explicit Hessians
    assert verify(nlp, res.x, res.lam_g, res.lam_x).verified


@pytest.mark.parametrize("qpsol", ["qpoases", "osqp"])
def test_sqpmethod_other_qp_solvers(qpsol: str, capfd: pytest.CaptureFixture[str]) -> None:
    if not ca.has_conic(qpsol):
        pytest.skip(f"casadi has no conic plugin {qpsol!r}")
    nlp, res = _solve("casadi-sqpmethod", "eq-qp", qpsol=qpsol)
    assert res.status == Status.CONVERGED, res.message
    np.testing.assert_allclose(res.x, eq_qp_solution()[0], atol=1e-4)
    assert "qpOASES" not in capfd.readouterr().out  # banners silenced unless verbose


def test_casadi_solver_is_built_once_per_problem() -> None:
    """Construction (CasADi differentiating the problem) stays outside the timed solve and is
    reused by a disturbed copy sharing the same symbols."""
    from robobench.solvers import casadi_solvers as cs

    nlp = build_problem("hs071")
    _solve("casadi-ipopt", nlp)
    n = len(cs._CACHE)
    _, res = _solve("casadi-ipopt", nlp.copy())
    assert len(cs._CACHE) == n and res.status == Status.CONVERGED


def test_evaluator_failure_is_an_error_result(monkeypatch: pytest.MonkeyPatch) -> None:
    nlp = build_problem("hs071")

    def boom(x: np.ndarray) -> float:
        raise FloatingPointError("evaluation blew up")

    monkeypatch.setattr(nlp, "f", boom)
    for name in ("ipopt", "slsqp", "trust-constr"):
        res = _solver(name)().solve(nlp, nlp.x0)
        assert res.status == Status.ERROR and "blew up" in res.message, (name, res.message)


def test_plugin_failure_is_an_error_result() -> None:
    """A plugin that cannot take the problem (here: Ipopt asked for a linear solver that is
    not installed) comes back as Status.ERROR with the plugin's text, never as an exception."""
    _, res = _solve("casadi-ipopt", "hs071", linear_solver="ma57")
    assert res.status == Status.ERROR and res.message


def test_mpcc_is_solved_or_honestly_failed() -> None:
    """On a degenerate complementarity problem every adapter returns a Result; a claim of
    convergence is not taken on trust (the KKT check may still reject the point)."""
    for name in ADAPTERS:
        if not get_solver(name).available()[0]:
            continue
        nlp, res = _solve(name, "mpcc-toy")
        assert isinstance(res.status, Status) and res.x.shape == (2,)
        verify(nlp, res.x, res.lam_g, res.lam_x)  # never raises


def test_sqpmethod_without_return_status_is_an_error_result() -> None:
    """CasADi 3.8.2's sqpmethod with eigen-clip convexification can stop without a return
    status, and then stats() raises: the adapter must still return a Result."""
    nlp, res = _solve("casadi-sqpmethod", "cartpole-swingup", convexify="eigen-clip")
    assert isinstance(res.status, Status) and res.x.shape == (nlp.n,)
    if res.status == Status.ERROR:
        assert res.message


def test_unavailable_backends_say_why(monkeypatch: pytest.MonkeyPatch) -> None:
    """A missing cyipopt or an unloadable CasADi plugin gives (False, one-line reason), and a
    solve attempt an error Result, not an exception."""
    from robobench.solvers import casadi_solvers, ipopt

    def no_cyipopt() -> None:
        raise ImportError("No module named 'cyipopt'")

    monkeypatch.setattr(ipopt, "_cyipopt", no_cyipopt)
    ok, why = ipopt.IpoptSolver.available()
    assert not ok and "cyipopt" in why
    nlp = build_problem("hs071")
    res = ipopt.IpoptSolver().solve(nlp, nlp.x0)
    assert res.status == Status.ERROR and "cyipopt" in res.message

    class Missing(casadi_solvers.CasadiIpopt):
        plugin = "no-such-plugin"

    ok, why = Missing.available()
    assert not ok and "no-such-plugin" in why and "\n" not in why
    assert Missing().solve(nlp, nlp.x0).status == Status.ERROR


def test_ipopt_stops_at_the_wall_clock_even_when_cpu_time_lags(monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    """An objective that sleeps spends wall-clock time but no CPU time (a loaded machine, as
    Ipopt 3.11's max_cpu_time sees it): the adapter still stops at max_time, with the
    iterate, as a time limit, so the harness need not kill it with nothing stored."""
    import time

    nlp = build_problem("rosenbrock-box")
    f = nlp.f

    def sleepy(x: np.ndarray) -> float:
        time.sleep(0.02)
        return f(x)

    monkeypatch.setattr(nlp, "f", sleepy)
    t0 = time.perf_counter()
    _, res = _solve("ipopt", nlp, max_time=0.15)
    assert res.status == Status.TIME_LIMIT, res.message
    assert time.perf_counter() - t0 < 0.6
    assert np.all(np.isfinite(res.x)) and res.iterations >= 1
