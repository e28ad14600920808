"""Figures drawn from stored solutions: `robobench plot` (runplot.py) and the report sections
of trajectories.py, on a small store of real solver runs (no mocked solutions: the figures must
be rebuilt from what the runner actually stores)."""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from robobench.bench.runner import execute_plan
from robobench.bench.spec import RunSpec
from robobench.bench.store import Store
from robobench.errors import BadInput
from robobench.problems.registry import parse_problem_id
from robobench.report import build_report
from robobench.report import profiles as P
from robobench.report.context import ReportContext
from robobench.report.rebuild import definition
from robobench.report.robotfigs import contact_instants
from robobench.report.runplot import plot_run, resolve_key
from robobench.report.sections import robots, scaling, trajectories, validation
from robobench.report.selection import representative

#: (study, problem, solver, formulation, start, seed): one run of each kind of picture
SPECS = [
    ("figs", "arm-two-walls:N=6", "casadi-ipopt", "product-eq", "reference", 0),
    ("figs", "arm-ig", "ipopt", "product-eq", "random", 1),
    ("figs", "quadruped-ig-mpcc", "casadi-ipopt", "scholtes:1e-8", "reference", 0),
    ("figs", "block-1d:N=4", "ipopt", "product-eq", "reference", 0),
    ("figs", "block-1d:N=4", "casadi-ipopt", "product-eq", "reference", 0),
    # one study only: each study adds its own block of figures to the report (time)
    ("figs", "arm-reach:N=4", "ipopt", "product-eq", "reference", 0),
    ("figs", "arm-reach:N=8", "ipopt", "product-eq", "reference", 0),
]


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("trajfig") / "results"
    specs = [RunSpec(study=st, problem=parse_problem_id(p)[2], solver=s, formulation=f,
                     start=start, seed=seed, timeout=60.0)
             for st, p, s, f, start, seed in SPECS]
    rows = execute_plan(specs, Store(root), jobs=1)
    assert len(rows) == len(SPECS)
    return root


@pytest.fixture(scope="module")
def runs(store_dir: Path) -> pd.DataFrame:
    return Store(store_dir).runs()


def _key(runs: pd.DataFrame, name: str, solver: str | None = None) -> str:
    sel = runs[runs["problem_name"] == name]
    if solver:
        sel = sel[sel["solver"] == solver]
    return str(sel["run_key"].iloc[0])


def test_runs_are_solved(runs: pd.DataFrame) -> None:
    # the pictures are of real solutions: every run of the small store must be solved
    assert runs["solved"].all(), runs[["problem", "solver", "status", "verify_reason"]]


@pytest.mark.parametrize("name", ["arm-two-walls", "arm-ig", "quadruped-ig-mpcc", "block-1d"])
def test_plot_run_writes_png_and_svg(store_dir: Path, runs: pd.DataFrame, tmp_path: Path,
                                     name: str) -> None:
    key = _key(runs, name)
    out = plot_run(str(store_dir), key, str(tmp_path / f"{name}.png"))
    assert out == tmp_path / f"{name}.png"
    w, h = _png_size(out)
    assert w >= 600 and h >= 300
    assert out.with_suffix(".svg").read_text().lstrip().startswith("<?xml")


def test_plot_run_default_path_and_prefix(store_dir: Path, runs: pd.DataFrame, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    key = _key(runs, "arm-two-walls")
    out = plot_run(str(store_dir), key[:8], None)
    assert out == Path("reports") / f"run-{key}.png"
    assert (tmp_path / out).is_file() and (tmp_path / out).with_suffix(".svg").is_file()
    # an existing directory as --out: the default file name inside it
    (tmp_path / "plots").mkdir()
    key = _key(runs, "arm-ig")
    assert plot_run(str(store_dir), key, str(tmp_path / "plots")) == \
        tmp_path / "plots" / f"run-{key}.png"


def test_plot_run_bad_input(store_dir: Path, runs: pd.DataFrame, tmp_path: Path) -> None:
    with pytest.raises(BadInput, match="no stored run"):
        plot_run(str(store_dir), "ffffffffffffffffffff", str(tmp_path / "x.png"))
    with pytest.raises(BadInput, match="at least 6"):
        plot_run(str(store_dir), _key(runs, "arm-ig")[:4], str(tmp_path / "x.png"))
    with pytest.raises(BadInput, match="no results store"):
        plot_run(str(tmp_path / "nowhere"), "abcdef", None)
    # messages are one line (the CLI prints them after "error:")
    try:
        plot_run(str(store_dir), "0123456789", None)
    except BadInput as exc:
        assert "\n" not in str(exc)


def test_ambiguous_prefix_and_nothing_to_plot(tmp_path: Path) -> None:
    st = Store(tmp_path / "res")
    for key in ("abcdef0001", "abcdef0002"):
        st.write_run({"run_key": key, "study": "s", "problem": "arm-ig:robot=lwr4,target=0",
                      "problem_name": "arm-ig", "solver": "ipopt", "status": "error",
                      "verified": False, "solved": False})
    with pytest.raises(BadInput, match="ambiguous"):
        resolve_key(st, "abcdef")
    # an error run: no solution, no trace
    with pytest.raises(BadInput, match="nothing to plot"):
        plot_run(str(tmp_path / "res"), "abcdef0001", str(tmp_path / "p.png"))


def _section(html: str, anchor: str) -> str:
    m = re.search(rf'<section id="{anchor}">(.*?)</section>', html, re.S)
    assert m, f"no section {anchor}"
    return m.group(1)


def test_report_has_trajectory_and_robot_figures(store_dir: Path, tmp_path: Path) -> None:
    index = build_report(store_dir, tmp_path / "out", strict=True)
    html = index.read_text()
    figs = tmp_path / "out" / "figures"
    traj = _section(html, "section-trajectories")
    assert "<figure>" in traj and "arm-two-walls" in traj and "Based on 1 run." in traj
    assert list(figs.glob("trajectory-arm-two-walls-*.png"))
    assert list(figs.glob("trajectory-arm-reach-*.png"))
    robots = _section(html, "section-robots")
    assert robots.count("<figure>") == 2  # arm-ig and quadruped-ig-mpcc
    assert (figs / "robots-arm-ig.png").is_file()
    assert (figs / "robots-quadruped-ig-mpcc.svg").is_file()
    scaling = _section(html, "section-scaling")
    assert "<figure>" in scaling and "time/iteration ∝ N^" in scaling
    validation = _section(html, "section-validation")
    assert "block-1d:N=4: 2/2 configs agree" in validation
    assert (figs / "validation.png").is_file()
    # every figure of these sections is listed for the next build's cleanup
    manifest = (figs / "MANIFEST.txt").read_text()
    assert "figures/robots-arm-ig.png" in manifest


def test_sections_without_data_return_none(tmp_path: Path) -> None:
    runs = P.normalize_runs(pd.DataFrame({
        "run_key": ["k1"], "study": ["s"], "problem": ["hs071"], "problem_name": ["hs071"],
        "solver": ["ipopt"], "solver_options": ["{}"], "start": ["reference"], "seed": [0],
        "disturbance": [0.0], "f": [17.0],
        "solved": [True], "verified": [True], "status": ["converged"],
        "iterations": [8], "inner_iterations": [0], "wall_time": [0.01], "n_grad": [9]}))
    ctx = ReportContext(Store(tmp_path / "none"), runs, tmp_path / "out")
    for fn in (trajectories.section_trajectories, robots.section_robots,
               scaling.section_scaling, validation.section_validation):
        assert not fn(ctx)


def test_validation_table_marks_agreement() -> None:
    df = pd.DataFrame({
        "problem": ["p"] * 4, "config": ["a", "b", "c", "d"],
        "f": [12.0, 12.0 * (1 + 5e-7), 12.0 * (1 + 1e-4), 11.0],
        "verified": [True, True, True, False]})
    tab = validation.validation_table(df).set_index("config")
    assert tab.loc["a", "agrees"] == "yes" and tab.loc["b", "agrees"] == "yes"
    assert tab.loc["c", "agrees"] == "no"
    assert tab.loc["c", "max_rel_diff"] == pytest.approx(1e-4)
    # an unverified run never sets the reference optimum, even with a lower f
    assert tab.loc["d", "agrees"] == "not verified"
    assert (tab["f_best"] == 12.0).all()


def test_slope_and_instants() -> None:
    ns = np.array([10.0, 20.0, 50.0, 100.0])
    assert scaling._fit_slope(ns, 3e-4 * ns**1.5) == pytest.approx(1.5)
    assert math.isnan(scaling._fit_slope(ns[:1], ns[:1]))
    d = definition(parse_problem_id("arm-two-walls:N=6")[2])
    assert contact_instants(d) == [(0.0, "start"), (1.0, "wall1"), (2.0, "wall2, end")]
    d = definition(parse_problem_id("arm-pick-place:N=4")[2])
    assert contact_instants(d) == [(0.0, "start, table"), (1.0, "middle"),
                                      (2.0, "table, end")]


def test_representative_prefers_solved_lowest_f() -> None:
    g = pd.DataFrame({"run_key": ["a", "b", "c"], "solved": [False, True, True],
                      "f": [0.1, 2.0, 1.0], "inf_pr": [1e-9, 1e-9, 1e-9],
                      "x": [[1.0], [1.0], [1.0]]})
    assert representative(g)["run_key"] == "c"
    g["solved"] = False
    g["inf_pr"] = [1e-3, 1e-8, 1e-2]
    assert representative(g)["run_key"] == "b"
