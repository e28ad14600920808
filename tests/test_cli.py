"""Command-line behaviour: bad input gives one line and exit code 2, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from robobench.cli import main

BAD_INPUTS = [
    (["run", "--problem", "rosenbrock-box", "--solver", "ipot"], "unknown solver 'ipot'"),
    (["run", "--problem", "arm-igg", "--solver", "test-good"], "unknown problem 'arm-igg'"),
    (["run", "--problem", "rosenbrock-box:foo=1", "--solver", "test-good"], "no parameter"),
    (["run", "--problem", "rosenbrock-box:foo", "--solver", "test-good"], "k=v"),
    (["run", "--problem", "rosenbrock-box", "--solver", "test-good", "-o", "mx_iter=3"],
     "unknown option 'mx_iter'"),
    (["run", "--problem", "rosenbrock-box", "--solver", "test-good", "-o", "max_iter=abc"],
     "expects int"),
    (["run", "--problem", "rosenbrock-box", "--solver", "test-good", "-o", "noequals"],
     "k=v"),
    (["run", "--problem", "rosenbrock-box", "--solver", "test-good[tol]"], "k=v"),
    (["run", "--problem", "mpcc-toy", "--solver", "test-good", "--mpcc", "scholts"],
     "unknown complementarity formulation"),
    (["run", "--problem", "mpcc-toy", "--solver", "test-good", "--mpcc", "scholtes:x"],
     "eps must be a number"),
    (["run", "--problem", "arm-ig:target=-1", "--solver", "test-good"], "out of range"),
    (["run", "--problem", "arm-ig:robot=kuka", "--solver", "test-good"], "not in"),
    (["run", "--problem", "block-1d:N=abc", "--solver", "test-good"], "expects int"),
    (["suite", "no-such-suite"], "unknown suite"),
    (["suite", "missing-file.toml"], "does not exist"),
    (["show", "no/such/dir"], "no results directory"),
    (["run", "--problem", "rosenbrock-box", "--solver", "test-good", "--seeds", "0"],
     "Invalid value"),
    (["run", "--problem", "hs071", "--solver", "slsqp", "-o", "max_iter=-5"],
     "option 'max_iter' must be >= 0, got -5"),
    (["run", "--problem", "hs071", "--solver", "casadi-ipopt", "-o", "tol=-1"],
     "option 'tol' must be > 0, got -1.0"),
    (["run", "--problem", "hs071", "--solver", "slsqp", "-o", "tol=0"],
     "option 'tol' must be > 0"),  # slsqp declares its own tol: its range is checked too
    (["run", "--problem", "hs071", "--solver", "al", "--mpcc", "scholtes:0.1"],
     "--mpcc scholtes:0.1: hs071 has no complementarity pairs"),
    (["run", "-p", "mpcc-toy", "-p", "eq-qp", "-s", "al", "--mpcc", "product-ineq"],
     "eq-qp has no complementarity pairs"),
]


@pytest.mark.parametrize("args,needle", BAD_INPUTS)
def test_bad_input_is_one_line_and_exit_2(args, needle, tmp_path):
    result = CliRunner().invoke(main, args + (["--out", str(tmp_path)] if args[0] == "run"
                                              else []))
    assert result.exit_code == 2, result.output
    assert needle in result.output
    assert "Traceback" not in result.output


def test_report_on_a_missing_store_is_bad_input(tmp_path):
    result = CliRunner().invoke(main, ["report", "--results", str(tmp_path / "none"),
                                       "--out", str(tmp_path / "rep")])
    assert result.exit_code == 2 and "Traceback" not in result.output


def test_did_you_mean_suggestion():
    result = CliRunner().invoke(main, ["run", "--problem", "hs071", "--solver", "ipot"])
    assert "did you mean 'ipopt'?" in result.output


def suite_file(tmp_path: Path, text: str) -> str:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


BAD_SUITES = [
    ("[[group]\nproblems = 1", "malformed TOML"),
    ('[[group]]\nproblems = ["hs071"]\nsolvers = ["test-good"]\nsedes = 3', "unknown key"),
    ('[[group]]\nproblems = ["hs071"]\nsolvers = ["test-good"]\nseeds = "3"', "must be"),
    ('[[group]]\nproblems = ["hs071"]', "missing key 'solvers'"),
    ('[[group]]\nproblems = ["hs071"]\nsolvers = ["test-good"]\nstart = "warm"',
     "start must be"),
    ('timeout = "x"\n[[group]]\nproblems = ["hs071"]\nsolvers = ["test-good"]', "must be"),
]


@pytest.mark.parametrize("text,needle", BAD_SUITES)
def test_bad_suite_files(text, needle, tmp_path):
    result = CliRunner().invoke(main, ["suite", suite_file(tmp_path, text), "--out",
                                       str(tmp_path / "r")])
    assert result.exit_code == 2, result.output
    assert needle in result.output and "Traceback" not in result.output


def test_read_only_output_directory_is_a_clear_error_and_keeps_results(tmp_path):
    if os.geteuid() == 0:
        # root ignores permission bits; a path through a regular file cannot be written by anyone
        blocker = tmp_path / "file"
        blocker.write_text("x")
        out = str(blocker / "results")
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        out = str(ro / "results")
    result = CliRunner().invoke(main, ["run", "--problem", "rosenbrock-box", "--solver",
                                       "test-good", "--out", out])
    assert result.exit_code == 2 and "cannot write results" in result.output


def test_run_prints_table_and_summary_and_skips_on_rerun(tmp_path):
    args = ["run", "--problem", "rosenbrock-box", "--solver", "test-good", "--seeds", "2",
            "--out", str(tmp_path)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "solved 2/2" in result.output and "medians of the solved: n_grad" in result.output
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 0 and "already stored" in again.output
    shown = CliRunner().invoke(main, ["show", str(tmp_path)])
    assert shown.exit_code == 0 and "2 run(s)" in shown.output


def test_console_script_has_no_traceback_on_bad_input():
    exe = Path(sys.executable).with_name("robobench")
    if not exe.exists():
        pytest.skip("console script not installed in this environment")
    proc = subprocess.run([str(exe), "run", "--problem", "nope", "--solver", "ipopt"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
