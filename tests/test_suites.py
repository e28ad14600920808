"""Bundled studies load and expand; the same suite and seeds give the same starts and counts."""

from __future__ import annotations

import numpy as np
import pytest

from robobench.bench.runner import execute_plan
from robobench.bench.spec import RunSpec
from robobench.bench.store import Store
from robobench.bench.suite import expand_group, filter_specs, load_suite, suite_names
from robobench.errors import BadInput
from robobench.problems import parse_problem_id


@pytest.mark.parametrize("name", suite_names())
def test_every_bundled_suite_loads(name):
    suite = load_suite(name)
    assert suite.specs and suite.description
    warm = [s for s in suite.specs if s.start == "warm"]
    # keys of the references only: a key builds its problem (digest), and scaling's N=200
    # problems take seconds to build for nothing here
    refs = {s.key for s in suite.specs if s.start == "reference"} if warm else set()
    for s in warm:
        assert s.warm_from in refs, "a warm start must have its reference in the suite"


def test_thesis_includes_the_chapter_suites():
    thesis = {s.key for s in load_suite("thesis").specs}
    for part in ("ch3-random", "ch4-contact"):
        assert {s.key for s in load_suite(part).specs} <= thesis


def test_warmstart_group_expands_reference_then_disturbed_runs():
    specs = expand_group("t", "t", {"kind": "warmstart", "problems": ["hs071"],
                                    "solvers": ["slsqp"], "reference": "slsqp",
                                    "logspace": [-2, 0, 3], "seeds": 2}, 10.0)
    ref, warm = specs[0], specs[1:]
    assert ref.start == "reference" and ref.phase == 0
    assert len(warm) == 6 and {w.warm_from for w in warm} == {ref.key}
    np.testing.assert_allclose(sorted({w.disturbance for w in warm}), [0.01, 0.1, 1.0])


def test_filters_keep_the_reference_of_warm_runs():
    specs = load_suite("ch3-warmstart").specs
    kept = filter_specs(specs, ("slsqp",), ("arm-ig",))
    assert {s.solver for s in kept if s.start == "warm"} == {"slsqp"}
    assert sum(s.start == "reference" for s in kept) == 1
    with pytest.raises(BadInput):
        filter_specs(specs, ("no-such-solver",))


def test_problem_filter_matches_the_full_id():
    specs = [RunSpec("f", parse_problem_id(p)[2], "ipopt", start="reference")
             for p in ("block-1d:N=5", "block-1d:N=7", "arm-ig")]
    kept = filter_specs(specs, (), ("*N=7*",))
    assert [s.problem for s in kept] == [parse_problem_id("block-1d:N=7")[2]]
    assert len(filter_specs(specs, (), ("block-1d",))) == 2  # the name alone still matches


def test_same_suite_and_seeds_give_identical_starts_and_counters(tmp_path):
    specs = [RunSpec("repro", p, s, {}, "product-eq", "random", seed, timeout=60)
             for p in ("arm-ig", "quadruped-ig") for s in ("al", "ipopt", "slsqp")
             for seed in (0, 1)]
    frames = []
    for i, jobs in enumerate((1, 2)):  # serial and parallel must agree
        execute_plan(specs, Store(tmp_path / str(i)), jobs=jobs)
        frames.append(Store(tmp_path / str(i)).runs(heavy=True).sort_values("run_key")
                      .reset_index(drop=True))
    a, b = frames
    assert list(a["run_key"]) == list(b["run_key"])
    for col in ("n_f", "n_grad", "n_g", "n_jac", "n_hess", "iterations", "status"):
        assert list(a[col]) == list(b[col]), col
    for xa, xb in zip(a["x0"], b["x0"], strict=True):
        np.testing.assert_array_equal(xa, xb)
