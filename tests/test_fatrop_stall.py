"""The toy that reproduces casadi-fatrop's stall (robobench/fatrop_stall.py, docs/solvers.md).

Records the current behaviour of Fatrop 1.1.8 through CasADi 3.8.2: the strict xfail turns into
a failure the day Fatrop converges on the toy (then the contact problems should be re-run)."""

from __future__ import annotations

import numpy as np
import pytest

from robobench.fatrop_stall import (
    MU_FLOOR,
    condensed_hessian,
    diagnose,
    limit_reduced_min_eig,
    null_space,
    riccati_test,
    solve_toy,
    toy_ocp,
    true_inertia,
)
from robobench.solvers import get_solver


@pytest.fixture(scope="module")
def toy_run():
    ok, why = get_solver("casadi-fatrop").available()
    if not ok:
        pytest.skip(why)
    toy = toy_ocp((4, 5))
    return toy, solve_toy(toy, "fatrop")


@pytest.mark.xfail(strict=True, reason="Fatrop 1.1.8 regularises (delta_w 20-160) at every "
                   "iteration once mu is at its floor and stops at an acceptable point")
def test_fatrop_converges_on_the_toy(toy_run) -> None:
    _, fat = toy_run
    assert fat["flag"] == 0


def test_fatrop_stops_at_a_regular_local_solution(toy_run) -> None:
    toy, fat = toy_run
    assert fat["flag"] == 2  # StopAtAcceptablePoint, not max_iter
    ipo = solve_toy(toy, "ipopt", fat["x"])
    assert ipo["success"] and ipo["iterations"] <= 15
    assert np.abs(ipo["x"] - fat["x"]).max() < 1e-6
    # the primal-dual system has the right inertia there, for any large Sigma ...
    assert limit_reduced_min_eig(toy, fat["x"], fat["lam_g"]) > 0.1
    W, JE = condensed_hessian(toy, fat["x"], fat["lam_g"], MU_FLOOR)
    assert true_inertia(W, JE)["correct"]
    # ... and with a looser tolerance Fatrop ends before mu reaches its floor
    assert solve_toy(toy, "fatrop", options={"tol": 1e-6})["flag"] == 0


def test_riccati_replica_fails_only_when_sigma_is_huge(toy_run) -> None:
    toy, fat = toy_run
    d = {r["sigma_scale"]: r for r in diagnose(toy, fat["x"], fat["lam_g"],
                                                scales=(1.0, 1e4, 1e10))}
    assert d[1.0]["riccati_passes"] and d[1e4]["riccati_passes"]
    assert not d[1e10]["riccati_passes"]
    assert 1.0 <= d[1e10]["delta_w_needed"] <= 1e4  # the size of Fatrop's delta_w


def test_riccati_replica_agrees_with_the_dense_inertia() -> None:
    """On random well-scaled OCPs (a pure-state equality at one stage, an indefinite Hessian)
    the replica's verdict equals the sign of the reduced Hessian's smallest eigenvalue."""
    rng = np.random.default_rng(3)
    agree = n_pd = 0
    for _ in range(40):
        K, nx, nu = 4, 2, 2
        stages, n = [], K * (nx + nu) - nu
        for k in range(K):
            m = (nu if k < K - 1 else 0) + nx
            A = rng.normal(size=(m, m))
            W = A @ A.T / m + rng.uniform(-0.5, 0.3) * np.eye(m)
            Geq = np.zeros((0, m))
            if k == 2:
                Geq = np.concatenate([np.zeros((1, nu)), rng.normal(size=(1, nx))], axis=1)
            d = {"nu": nu if k < K - 1 else 0, "nx": nx, "W": W, "Geq": Geq}
            if k < K - 1:
                d["BA"] = rng.normal(size=(nx, nu + nx))
            stages.append(d)
        # dense: variables (u_0, x_0, u_1, x_1, ...), dynamics and path rows as equalities
        off = np.cumsum([0] + [s["nu"] + s["nx"] for s in stages])
        Wd = np.zeros((n, n))
        rows = []
        for k, s in enumerate(stages):
            sl = slice(off[k], off[k + 1])
            Wd[sl, sl] = s["W"]
            for r in s["Geq"]:
                row = np.zeros(n)
                row[sl] = r
                rows.append(row)
            if k < K - 1:
                for i in range(nx):
                    row = np.zeros(n)
                    row[sl] = -s["BA"][i]
                    row[off[k + 1] + stages[k + 1]["nu"] + i] = 1.0
                    rows.append(row)
        E = np.array(rows)
        Z = null_space(E)
        dense_pd = np.linalg.eigvalsh(Z.T @ Wd @ Z).min() > 1e-9
        agree += riccati_test(stages)[0] == dense_pd
        n_pd += dense_pd
    assert agree == 40 and 5 <= n_pd <= 35  # both verdicts occur
