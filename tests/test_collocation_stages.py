"""nlp.stages on the collocation problems, and casadi-fatrop using it."""

from __future__ import annotations

import numpy as np
import pytest

from robobench.errors import BadInput
from robobench.kkt import verify
from robobench.problems.registry import build_problem
from robobench.solvers import get_solver
from robobench.solvers.base import Status


@pytest.mark.parametrize("pid", ["block-1d:N=6", "cartpole-swingup:N=6", "arm-reach:N=6",
                                 "arm-two-walls:N=6,friction=noslip", "arm-pick-place:N=6"])
def test_stages_partition_and_gap_rows(pid: str) -> None:
    nlp = build_problem(pid)
    st = nlp.stages
    assert st is not None, nlp.stages_reason
    N = nlp.definition.params.get("N", 6)
    assert st.count == N
    assert np.array_equal(np.sort(st.var_order()), np.arange(nlp.n))
    assert np.array_equal(np.sort(st.row_order()), np.arange(nlp.m))
    J = nlp.jac_raw(nlp.x0 + 0.1).toarray()
    stage_of = np.empty(nlp.n, int)
    for k in range(st.count):
        stage_of[st.x[k]] = stage_of[st.u[k]] = k
    for k in range(st.count):
        rows = st.path[k]
        cols = np.flatnonzero(np.any(J[rows] != 0, axis=0))
        assert np.all(stage_of[cols] == k)
        if k + 1 < st.count:
            block = J[np.ix_(st.gap[k], st.x[k + 1])]
            assert np.allclose(block, st.gap_sign * np.eye(st.x[k + 1].size))
            others = np.setdiff1d(np.arange(nlp.n), np.concatenate([st.x[k], st.u[k],
                                                                    st.x[k + 1]]))
            assert not np.any(J[np.ix_(st.gap[k], others)])
    # the state of stage k is q(t_k), q̇(t_k): a_k, b_k in the standard basis
    lay = nlp.definition.info["collocation"]
    assert list(st.x[1]) == list(np.asarray(lay["state_idx"])[1, :2].reshape(-1))


def test_no_stages_where_the_structure_does_not_hold() -> None:
    assert build_problem("arm-reach:N=4,poly=lagrange").stages is None
    nlp = build_problem("hs071")
    assert nlp.stages is None and nlp.stages_reason == ""


def _fatrop():
    cls = get_solver("casadi-fatrop")
    ok, why = cls.available()
    if not ok:
        pytest.skip(why)
    return cls()


def test_fatrop_structured_matches_ipopt_on_arm_reach() -> None:
    fat = _fatrop()
    nlp = build_problem("arm-reach:N=10")
    res = fat.solve(nlp, nlp.x0)
    assert res.solver_specific["structure"] == "stages"
    assert res.solver_specific["stages"] == 10
    assert res.solver_specific["stage_dims"]["nx"] == [14] * 10
    tm = res.solver_specific["fatrop_timings"]
    assert 0 < tm["compute_sd_time"] <= tm["time_total"] <= res.wall_time
    assert verify(nlp, res.x, res.lam_g, res.lam_x).verified
    ref = get_solver("casadi-ipopt")().solve(nlp.copy(), nlp.x0)
    assert abs(res.f - ref.f) <= 1e-6 * max(1.0, abs(ref.f))


def test_fatrop_structure_option() -> None:
    fat = _fatrop()
    with pytest.raises(BadInput, match="no stage structure"):
        fat.solve(build_problem("hs071"), build_problem("hs071").x0,
                  options={"structure": "stages"})
    nlp = build_problem("hs071")
    res = fat.solve(nlp, nlp.x0)
    assert res.solver_specific["structure"] == "none"


def test_fatrop_status_from_its_own_flag() -> None:
    """The status comes from Fatrop's return_flag, not CasADi's return_status (1 on any failure)."""
    fat = _fatrop()
    nlp = build_problem("arm-reach:N=10")
    res = fat.solve(nlp, nlp.x0, options={"max_iter": 2})
    assert res.status is Status.MAX_ITER
    assert res.solver_specific["return_code"] == 1
    # what Fatrop 1.1.8 through CasADi 3.8.2 returned when it stopped at an acceptable point
    # (the toy OCP of docs/solvers.md with acceptable_iter 5)
    acc = {"return_status": 1, "success": False, "unified_return_status": "SOLVER_RET_UNKNOWN",
           "fatrop": {"return_flag": 2, "iterations_count": 45}}
    assert fat.status(acc, {}, False, 0.1) is Status.ACCEPTABLE
    assert fat.status_text(acc) == "StopAtAcceptablePoint (2)"
