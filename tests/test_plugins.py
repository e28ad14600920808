"""Plugins: the package of docs/extending.md installed with pip (entry points) and the same
modules as plugin files, run through `robobench run` and `robobench suite` with -j 2 and with
--dask local:2; names registered twice are refused; editing a plugin problem makes new runs."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from robobench.cli import main
from robobench.errors import BadInput
from robobench.plugins import load_file
from robobench.solvers import register_solver

ROBOBENCH = Path(sys.executable).with_name("robobench")
DOC = Path(__file__).parents[1] / "docs" / "extending.md"
needs_script = pytest.mark.skipif(not ROBOBENCH.exists(), reason="console script not installed")
REGISTER_SOLVER = '\nfrom robobench.solvers import register_solver\n' \
                  'register_solver("penalty-lbfgsb", PenaltyLBFGSB)\n'


def doc_files() -> dict[str, str]:
    """The files of the walkthrough in docs/extending.md (``<!-- file: NAME -->`` blocks)."""
    found = re.findall(r"<!-- file: (\S+) -->\n```\w*\n(.*?)```", DOC.read_text(), re.S)
    files = dict(found)
    assert {"pyproject.toml", "robobench_planar/problems.py", "robobench_planar/solver.py",
            "planar.toml"} <= set(files), "docs/extending.md lost a file of its walkthrough"
    return files


def write_files(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def robobench(args: list[str], cwd: Path, env: dict[str, str] | None = None,
              timeout: float = 240) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(ROBOBENCH), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return proc


def stored(out: Path) -> list[dict]:
    from robobench.bench.store import Store

    return Store(out).runs().to_dict("records")


@pytest.fixture(scope="module")
def planar_package(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """The walkthrough's package, installed with pip into its own site directory."""
    root = tmp_path_factory.mktemp("planar")
    write_files(root / "pkg", doc_files())
    site = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                    "--no-index", "--quiet", "--target", str(site), str(root / "pkg")],
                   check=True, capture_output=True, timeout=300)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(site) + os.pathsep + env.get("PYTHONPATH", "")
    return root, env


@needs_script
def test_installed_package_runs_through_run_and_suite_with_j2_and_dask(planar_package):
    root, env = planar_package
    listed = robobench(["list", "problems", "--no-sizes"], root, env).stdout
    assert re.search(r"^planar-reach\s+ig\s+reach=1.2$", listed, re.M), listed

    run = robobench(["run", "-p", "planar-reach", "-p", "planar-reach:reach=1.6", "-s",
                     "penalty-lbfgsb", "-s", "slsqp", "--seeds", "2", "-j", "2", "--out",
                     str(root / "run"), "--format", "csv"], root, env)
    rows = list(csv.DictReader(io.StringIO(run.stdout)))
    assert len(rows) == 8 and {r["solver"] for r in rows} == {"penalty-lbfgsb", "slsqp"}
    assert all(r["status"] == "converged" and r["verified"] == "True" for r in rows), rows

    suite = str(root / "pkg" / "planar.toml")
    cols = ["run_key", "solver", "status", "verified", "n_grad", "f"]
    frames = []
    for flag in (["-j", "2"], ["--dask", "local:2"]):
        out = root / flag[-1].replace(":", "_")
        robobench(["suite", suite, "--out", str(out), *flag], root, env)
        got = sorted(({k: r[k] for k in cols} for r in stored(out)), key=lambda r: r["run_key"])
        assert len(got) == 12 and {r["solver"] for r in got} == {
            "penalty-lbfgsb", "slsqp", "casadi-ipopt"}
        frames.append(got)
    assert frames[0] == frames[1]  # the Dask workers found the entry points by themselves
    plugin = [r for r in frames[1] if r["solver"] == "penalty-lbfgsb"]
    assert all(r["status"] == "converged" and r["verified"] for r in plugin)


@needs_script
def test_plugin_files_run_with_j2_and_in_a_suite_on_dask(tmp_path):
    files = doc_files()
    write_files(tmp_path / "plug", {
        "problems.py": files["robobench_planar/problems.py"],
        "solver.py": files["robobench_planar/solver.py"] + REGISTER_SOLVER})
    run = robobench(["run", "--plugin", "plug/problems.py", "--plugin", "plug/solver.py",
                     "-p", "planar-reach:reach=0.9", "-s", "penalty-lbfgsb", "--seeds", "3",
                     "-j", "2", "--out", "r1", "--format", "json"], tmp_path)
    rows = json.loads(run.stdout)
    assert len(rows) == 3 and all(r["verified"] and r["status"] == "converged" for r in rows)
    (tmp_path / "suites").mkdir()
    (tmp_path / "suites" / "s.toml").write_text(
        'plugins = ["../plug/problems.py", "../plug/solver.py"]\n'
        '[[group]]\nproblems = ["planar-reach"]\nsolvers = ["penalty-lbfgsb"]\nseeds = 2\n')
    robobench(["suite", "suites/s.toml", "--dask", "local:2", "--out", "r2"], tmp_path)
    got = stored(tmp_path / "r2")
    assert len(got) == 2 and all(r["verified"] and r["solver"] == "penalty-lbfgsb" for r in got)


@needs_script
def test_editing_a_plugin_problem_changes_its_run_key(tmp_path):
    problems = tmp_path / "problems.py"
    text = doc_files()["robobench_planar/problems.py"]
    problems.write_text(text)
    args = ["run", "--plugin", str(problems), "-p", "planar-reach", "-s", "slsqp", "--out",
            "res", "--format", "json"]
    first = json.loads(robobench(args, tmp_path).stdout)[0]
    again = robobench(args, tmp_path)
    assert "1 run(s) already stored" in again.stderr
    assert json.loads(again.stdout)[0]["run_key"] == first["run_key"]
    assert "Q_REST = np.array([0.3, 0.6])" in text
    problems.write_text(text.replace("Q_REST = np.array([0.3, 0.6])",
                                     "Q_REST = np.array([0.3, 0.7])"))
    edited = robobench(args, tmp_path)
    assert "already stored" not in edited.stderr
    second = json.loads(edited.stdout)[0]
    assert second["run_key"] != first["run_key"] and second["problem"] == first["problem"]
    assert second["f"] != pytest.approx(first["f"])  # it really solved the edited problem
    assert len(stored(tmp_path / "res")) == 2


def test_a_problem_name_registered_twice_is_refused_naming_both(tmp_path):
    dup = tmp_path / "dup_problem.py"
    dup.write_text("from robobench.problems import register_problem\n\n"
                   "@register_problem('hs071', 'classic')\ndef mine():\n    pass\n")
    result = CliRunner().invoke(main, ["list", "problems", "--plugin", str(dup)])
    assert result.exit_code == 2, result.output
    line = result.output.strip()
    assert "\n" not in line and "problem 'hs071' is registered twice" in line
    assert "robobench/problems/classic.py:hs071" in line and f"{dup}:mine" in line


def test_a_solver_name_registered_twice_is_refused_naming_both(tmp_path):
    dup = tmp_path / "dup_solver.py"
    dup.write_text("from robobench.solvers import register_solver\n"
                   "from robobench.solvers.base import Solver\n\n"
                   "class Mine(Solver):\n    name = 'slsqp'\n\n"
                   "register_solver('slsqp', Mine)\n")
    result = CliRunner().invoke(main, ["run", "--plugin", str(dup), "-p", "hs071", "-s",
                                       "slsqp", "--out", str(tmp_path / "r")])
    assert result.exit_code == 2, result.output
    line = result.output.strip()
    assert "solver 'slsqp' is registered twice" in line and "\n" not in line
    assert "robobench.solvers.scipy_solvers:SLSQPSolver (built in)" in line
    assert f"{dup}:Mine" in line


def test_the_same_plugin_reached_twice_registers_once(tmp_path, monkeypatch):
    from faulty import GoodSolver  # conftest loaded tests/faulty.py as a plugin file too

    faulty = Path(__file__).with_name("faulty.py")
    monkeypatch.chdir(faulty.parent)
    assert load_file("faulty.py") is load_file(faulty)
    register_solver("test-good", GoodSolver)  # the same class again: no error
    with pytest.raises(BadInput, match="registered twice"):
        register_solver("test-good", "faulty:LiarSolver")


@pytest.mark.parametrize("text,needle", [
    ("x = 1 / 0\n", "ZeroDivisionError: division by zero (line 1 of"),
    ("from robobench.problems import register_problem\n"
     "register_problem('a:b', 'classic')\n", "a name has no ':'"),
])
def test_a_broken_plugin_is_one_line_and_exit_2(tmp_path, text, needle):
    bad = tmp_path / "bad.py"
    bad.write_text(text)
    for args in (["--plugin", str(bad), "list", "solvers"],
                 ["list", "solvers", "--plugin", str(bad)]):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2 and needle in result.output, result.output
        assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output


def test_a_missing_plugin_file_is_bad_input(tmp_path):
    result = CliRunner().invoke(main, ["list", "solvers", "--plugin", str(tmp_path / "no.py")])
    assert result.exit_code == 2 and "does not exist" in result.output
