"""NOSBENCH files: written in the format from robobench's own MPCCs, read back as problems
(`nosbench:FILE.json`, suites with file globs), run, and exported round-trip."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from click.testing import CliRunner

from robobench.bench.suite import load_suite
from robobench.cli import main
from robobench.problems import build_problem
from robobench.problems import nosbench as NB
from robobench.problems.registry import problem_definition, problem_digest

MPCCS = ["mpcc-bard1", "mpcc-scholtes4", "quadruped-ig-mpcc:support=3", "arm-two-walls:N=4"]


def hand_written(path: Path, d) -> Path:
    """A file in the NOSBENCH fields written here, by hand, not by robobench's writer."""
    w = d.x
    p = d.p if d.p is not None else ca.SX(0, 1)

    def fun(name, expr):
        return ca.Function(name, [w, p], [expr]).serialize()

    data = {"w": w.serialize(), "p": p.serialize(), "w0": list(map(float, d.x0)),
            "lbw": list(map(float, d.lbx)), "ubw": list(map(float, d.ubx)),
            "p0": [] if d.p0 is None else list(map(float, d.p0)),
            "g_fun": fun("g_fun", d.g), "lbg": list(map(float, d.lbg)),
            "ubg": list(map(float, d.ubg)), "G_fun": fun("G_fun", d.comp_G),
            "H_fun": fun("H_fun", d.comp_H),
            "augmented_objective_fun": fun("augmented_objective_fun", d.f),
            "objective_fun": fun("objective_fun", d.f)}
    path.write_text(json.dumps(data, indent=2))  # Infinity, as in the NOSBENCH files
    return path


def same_values(a, b, x) -> None:
    assert a.f_raw(x) == pytest.approx(b.f_raw(x), rel=1e-14, abs=1e-14)
    np.testing.assert_allclose(a.g_raw(x), b.g_raw(x), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(a.grad_raw(x), b.grad_raw(x), rtol=1e-14, atol=1e-14)
    for u, v in zip(a.comp_values(x), b.comp_values(x), strict=True):
        np.testing.assert_allclose(u, v, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("pid", MPCCS)
def test_a_file_in_the_format_loads_back_with_the_same_values(tmp_path, pid):
    d = problem_definition(pid)
    path = hand_written(tmp_path / "p.json", d)
    assert "Infinity" in path.read_text() or np.all(np.isfinite(d.lbx))
    ref, got = build_problem(pid), build_problem(f"nosbench:{path}")
    assert (got.n, got.m, got.meta.n_comp, got.meta.n_eq) == (ref.n, ref.m, ref.meta.n_comp,
                                                               ref.meta.n_eq)
    for name in ("lbx", "ubx", "lbg", "ubg", "x0"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    same_values(ref, got, ref.x0)
    same_values(ref, got, ref.random_start(1))


@pytest.mark.parametrize("pid", MPCCS)
def test_export_round_trips_digest_and_random_starts(tmp_path, pid):
    out = tmp_path / "e.json"
    result = CliRunner().invoke(main, ["export", pid, "--format", "nosbench", "-o", str(out)])
    assert result.exit_code == 0, result.output
    fields = json.loads(out.read_text())
    assert set(NB.REQUIRED) | {"p", "p0", "augmented_objective_fun", "objective_fun"} <= set(
        fields)
    back = problem_definition(f"nosbench:{out}")
    # what the solver sees is identical: the same digest (expressions, bounds, start box)
    assert problem_digest(f"nosbench:{out}") == problem_digest(pid)
    ref, got = build_problem(pid), build_problem(f"nosbench:{out}")
    np.testing.assert_array_equal(ref.random_start(3), got.random_start(3))
    assert back.f_best == problem_definition(pid).f_best
    same_values(ref, got, ref.random_start(2))


def test_run_al_on_a_nosbench_file_gives_the_runs_of_the_original(tmp_path):
    path = tmp_path / "quadruped.json"
    assert CliRunner().invoke(main, ["export", "quadruped-ig-mpcc", "-o", str(path)]
                              ).exit_code == 0
    rows = {}
    for pid in ("quadruped-ig-mpcc", f"nosbench:{path}"):
        r = CliRunner().invoke(main, ["run", "-p", pid, "-s", "al", "--seeds", "2", "--out",
                                      str(tmp_path / "res"), "--format", "json"])
        assert r.exit_code == 0, r.output
        rows[pid] = json.loads(r.stdout)
    a, b = rows.values()
    assert all(r["solved"] for r in a + b)
    assert [r["n_grad"] for r in a] == [r["n_grad"] for r in b]
    assert [r["f"] for r in a] == pytest.approx([r["f"] for r in b], rel=1e-12)
    assert {r["run_key"] for r in a}.isdisjoint(r["run_key"] for r in b)


def test_a_suite_takes_a_directory_of_files_relative_to_itself(tmp_path):
    files = tmp_path / "files"
    files.mkdir()
    for pid in ("mpcc-bard1", "mpcc-jr1", "mpcc-kth1"):
        NB.write(problem_definition(pid), files / f"{pid}.json")
    (tmp_path / "s.toml").write_text('[[group]]\nproblems = ["nosbench:files/*.json"]\n'
                                     'solvers = ["al"]\nseeds = 2\n')
    specs = load_suite(str(tmp_path / "s.toml")).specs
    assert sorted({s.problem for s in specs}) == [f"nosbench:{files / p}.json" for p in
                                                  ("mpcc-bard1", "mpcc-jr1", "mpcc-kth1")]
    assert len(specs) == 6


@pytest.mark.parametrize("change,needle", [
    (lambda d: d.pop("G_fun"), "missing field(s) G_fun"),
    (lambda d: d.update(lbw=d["lbw"][:-1]), "'lbw' has"),
    (lambda d: d.update(g_fun="not casadi"), "not a serialized CasADi Function"),
    (lambda d: d.update(w="xyz"), "not a serialized CasADi SX or MX symbol"),
])
def test_bad_files_are_one_line_errors(tmp_path, change, needle):
    data = NB.to_json(problem_definition("mpcc-bard1"))
    change(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    r = CliRunner().invoke(main, ["run", "-p", f"nosbench:{path}", "-s", "al", "--out",
                                  str(tmp_path / "r")])
    assert r.exit_code == 2 and needle in r.output, r.output
    assert r.output.strip().count("\n") == 0


@pytest.mark.parametrize("pid,needle", [("nosbench:/no/such.json", "no such file"),
                                         ("nosbench:", "needs a file")])
def test_missing_files_are_bad_input(tmp_path, pid, needle):
    r = CliRunner().invoke(main, ["run", "-p", pid, "-s", "al", "--out", str(tmp_path)])
    assert r.exit_code == 2 and needle in r.output
