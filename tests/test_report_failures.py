"""A report never hides a failure (issue 10 item 6, issue 14): a group whose runs all timed out
is drawn, a section that raises is shown as an error box while the others are still drawn,
unreadable fragments are counted in the page, and `robobench report` then exits 1."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner
from test_report import row, trace

from robobench.bench.store import Store
from robobench.cli import main
from robobench.report import build_report, register_section
from robobench.report import figures as F
from robobench.report.build import write_report


def timed_out_trace(n: int) -> list[dict[str, object]]:
    """What a killed or time-limited run leaves: iterations logged, infeasibilities not."""
    return [{"iteration": i, "f": 3.0 - i, "inf_pr": None, "inf_du": None, "n_grad": i}
            for i in range(n)]


def store_with_timed_out_group(root: Path) -> Store:
    st = Store(root)
    for solver in ("A", "B"):
        for seed in range(3):
            st.write_run(row(study="good", problem="p1", solver=solver, seed=seed,
                             n_grad=10 + seed), trace((5, 1, 1), (1, 0, 10 + seed)))
            st.write_run(row(study="slow", problem="q", solver=solver, seed=seed,
                             status="time_limit", verified=False, solved=False, f=None,
                             n_grad=None, wall_time=60.0), timed_out_trace(4))
    return st


def test_log_axis_of_nan_values_stays_linear():
    fig = F.new_figure(4, 3)
    ax = fig.subplots()
    ax.plot([1, 2, 3], [float("nan")] * 3)
    assert F._log(ax) is False and ax.get_yscale() == "linear"
    F.save_figure(fig, Path("/tmp") / f"rb-log-test-{id(fig)}")  # draws without raising
    fig2 = F.new_figure(4, 3)
    ax2 = fig2.subplots()
    ax2.plot([1, 2], [0.0, 5.0])
    assert F._log(ax2) is True and ax2.get_yscale() == "log"


def test_all_timed_out_group_is_drawn(tmp_path: Path):
    """On main this raised 'Data cannot be log-scaled' in the convergence curves of 'slow'."""
    store_with_timed_out_group(tmp_path / "res")
    res = write_report(tmp_path / "res", tmp_path / "out", strict=True)
    text = res.index.read_text()
    assert res.complete
    assert ">Study: slow</h2>" in text and ">Study: good</h2>" in text
    assert (tmp_path / "out" / "figures" / "study-slow-convergence.png").is_file()
    assert "0/3" in text


def test_failing_section_and_truncated_fragment_exit_1(tmp_path: Path, sections_snapshot):
    st = store_with_timed_out_group(tmp_path / "res")
    frag = next(iter(sorted(st.runs_dir.glob("*.parquet"))))
    data = frag.read_bytes()
    (st.runs_dir / "truncated.parquet").write_bytes(data[: len(data) // 2])

    def broken(ctx: object) -> str:
        raise ValueError("Data cannot be drawn")

    register_section("broken", broken, title="Broken section", order=160)
    res = CliRunner().invoke(main, ["report", "--results", str(tmp_path / "res"),
                                    "--out", str(tmp_path / "out")])
    assert res.exit_code == 1, res.output
    assert "truncated.parquet" in res.output and "Broken section" in res.output
    text = (tmp_path / "out" / "index.html").read_text()
    assert 'class="error"' in text
    assert "This section (Broken section) could not be drawn" in text
    assert "ValueError: Data cannot be drawn" in text
    assert "1 store fragment(s) could not be read" in text and "truncated.parquet" in text
    for title in ("Study: good", "Study: slow", "Environment"):
        assert f">{title}</h" in text  # every other section is drawn
    assert (tmp_path / "out" / "figures" / "study-good-grads.png").is_file()


def test_complete_report_exits_0(tmp_path: Path):
    store_with_timed_out_group(tmp_path / "res")
    res = CliRunner().invoke(main, ["report", "--results", str(tmp_path / "res"),
                                    "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert build_report(tmp_path / "res", tmp_path / "out").name == "index.html"




def test_plot_of_a_run_without_dual_infeasibility(tmp_path: Path):
    """SLSQP logs no inf_du: `robobench plot KEY` crashed on the log axis of NaN values."""
    st = Store(tmp_path / "res")
    r = row(solver="slsqp", problem="hs071", problem_name="hs071")
    st.write_run(r, [{"iteration": i, "f": 20.0 - i, "inf_pr": 10.0 ** -i, "inf_du": None,
                      "n_grad": i + 1} for i in range(5)])
    res = CliRunner().invoke(main, ["plot", str(r["run_key"]), "--results",
                                    str(tmp_path / "res"), "--out", str(tmp_path / "p.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "p.png").is_file() and (tmp_path / "p.svg").is_file()


def test_parallel_report_matches_in_process_and_no_svg(tmp_path: Path):
    """-j 2 saves the figures in worker processes: same page content as -j 1; --no-svg
    writes PNGs only, and the manifest lists what was written."""
    store_with_timed_out_group(tmp_path / "res")
    one = write_report(tmp_path / "res", tmp_path / "one", jobs=1)
    two = CliRunner().invoke(main, ["report", "--results", str(tmp_path / "res"), "--out",
                                    str(tmp_path / "two"), "-j", "2", "--no-svg"])
    assert two.exit_code == 0, two.output
    assert "[1/" in two.output  # progress lines
    a, b = one.index.read_text(), (tmp_path / "two" / "index.html").read_text()
    assert a.count("<img ") == b.count("<img ") > 0 and "robobench-figure-" not in b
    figs = tmp_path / "two" / "figures"
    assert list(figs.glob("*.png")) and not list(figs.glob("*.svg"))
    manifest = (figs / "MANIFEST.txt").read_text()
    assert ".png" in manifest and ".svg" not in manifest
