"""What the command prints: every column readable at 80 columns and in a pipe, CSV/JSON,
run keys that `plot` takes, summaries over every requested run, a progress bar that ticks."""

from __future__ import annotations

import csv
import io
import json
import os
import pty
import re
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from click.testing import CliRunner
from conftest import FAULTY_PLUGIN
from rich.console import Console

from robobench.bench.store import Store
from robobench.cli import main
from robobench.cli_output import PROBLEM, RUN_TABLE, RunProgress, table_lines

ROBOBENCH = Path(sys.executable).with_name("robobench")
needs_script = pytest.mark.skipif(not ROBOBENCH.exists(), reason="console script not installed")
LONG = "arm-two-walls:N=10,T=2.0,force=10.0,friction=none,poly=standard,robot=lwr4"
ROWS = [
    dict(run_key="1a2b3c4d5e6f7a8b9c0d", problem=LONG, solver="casadi-ipopt",
         solver_options="{}", start="random", seed=0, status="converged", verified=True,
         solved=True, f=1.23457e-05, n_grad=31, iterations=12, wall_time=0.0123),
    dict(run_key="9f8e7d6c5b4a39281706", problem=LONG, solver="al",
         solver_options='{"inner": "lbfgsb", "warm": "lsq"}', start="random", seed=11,
         status="time_limit", verified=False, solved=False, f=-123.457, n_grad=12345,
         iterations=100, wall_time=60.001, stored=True),
    dict(run_key="aaaaaaaabbbbbbbbcccc", problem="hs071", solver="slsqp", solver_options="{}",
         start="reference", seed=0, status="acceptable", verified=True, solved=False,
         f=float("nan"), n_grad=3, iterations=1, wall_time=0.5),
]
CELLS = ["1a2b3c4d", "9f8e7d6c*", "aaaaaaaa", "casadi-ipopt", "al[inner=lbfgsb,warm=lsq]",
         "random#11", "reference", "time_limit", "acceptable", "1.23457e-05", "-123.457",
         "12345", "0.0123", "60", LONG, "hs071"]


def readable(text: str, cells: list[str]) -> None:
    """Every cell's full text is there, nothing truncated: whole, or wrapped at its commas,
    '[' and hyphens into pieces that follow each other (on the lines below)."""
    flat = re.sub(r"\s+", " ", text)
    assert "…" not in text and "..." not in text
    for cell in cells:
        pieces = [p for p in re.split(r"(?<=[,\[-])", cell) if p]
        pos = 0
        for piece in pieces:
            pos = flat.find(piece, pos)
            assert pos >= 0, f"{cell!r} ({piece!r}) not readable in:\n{text}"
            pos += len(piece)
        assert cell in flat or len(pieces) > 1, f"{cell!r} not whole in:\n{text}"


@pytest.mark.parametrize("width", [80, 60, 100])
def test_narrow_tables_fit_and_keep_every_cell(width):
    lines = table_lines(RUN_TABLE, ROWS, width, PROBLEM)
    assert max(map(len, lines)) <= width, "\n".join(lines)
    readable("\n".join(lines), CELLS)
    for header in ("key", "solver", "start", "status", "verified", "solved", "f", "n_grad",
                   "iter"):
        assert re.search(rf"(^|\s){re.escape(header)}(\s|$)", "\n".join(lines)), header
    assert "time [s]" in "\n".join(lines) or re.search(r"time\s*\n.*\[s\]", "\n".join(lines))


def test_unlimited_width_is_one_line_per_run():
    lines = table_lines(RUN_TABLE, ROWS, None, PROBLEM)
    assert len(lines) == 2 + len(ROWS)
    assert lines[0].split() == ["problem", "key", "solver", "start", "status", "verified",
                                "solved", "f", "n_grad", "iter", "time", "[s]"]
    assert all(r["problem"] in ln for r, ln in zip(ROWS, lines[2:], strict=True))


RUN = ["run", "--plugin", FAULTY_PLUGIN, "-p", "rosenbrock-box", "-p", "hs071", "-s", "slsqp",
       "-s", "test-good", "--seeds", "2"]


@needs_script
def test_a_piped_run_is_plain_text_with_every_column(tmp_path):
    proc = subprocess.run([str(ROBOBENCH), *RUN, "--out", str(tmp_path)], capture_output=True,
                          text=True, timeout=240, env={**os.environ, "COLUMNS": "60"},
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "\x1b" not in out and "\x1b" not in proc.stderr  # no colours, no progress bar
    lines = out.splitlines()
    assert lines[0].split() == ["problem", "key", "solver", "start", "status", "verified",
                                "solved", "f", "n_grad", "iter", "time", "[s]"]
    table = [ln for ln in lines[2:] if re.match(r"(rosenbrock-box|hs071)\s+[0-9a-f]{8}\s", ln)]
    assert len(table) == 8  # one self-contained line per run, wider than COLUMNS if need be
    readable(out, ["rosenbrock-box", "hs071", "slsqp", "test-good", "random#1", "converged"])


@needs_script
def test_an_80_column_terminal_shows_every_column(tmp_path):
    master, slave = pty.openpty()
    proc = subprocess.Popen([str(ROBOBENCH), *RUN, "-p", "arm-two-walls:N=4", "--out",
                             str(tmp_path)], stdout=slave, stderr=subprocess.PIPE,
                            env={**os.environ, "COLUMNS": "80", "TERM": "dumb"})
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    assert proc.wait(timeout=240) == 0, proc.stderr.read()
    os.close(master)
    text = b"".join(chunks).decode().replace("\r\n", "\n")
    lines = text.splitlines()
    assert max(map(len, lines)) <= 80, "\n".join(ln for ln in lines if len(ln) > 80)
    readable(text, ["arm-two-walls:N=4,T=2.0,force=10.0,friction=none,poly=standard,"
                    "robot=lwr4", "rosenbrock-box", "hs071", "test-good", "random#1"])
    keys = Store(tmp_path).stored_keys()
    assert len(keys) == 12 and all(k[:8] in text for k in keys)
    for header in ("verified", "solved", "n_grad", "iter", "status"):
        assert header in text


def test_csv_and_json_carry_full_keys_and_values(tmp_path):
    args = ["run", "-p", "rosenbrock-box", "-s", "test-good", "--seeds", "2", "--out",
            str(tmp_path)]
    rows = list(csv.DictReader(io.StringIO(CliRunner().invoke(
        main, args + ["--format", "csv"]).stdout)))
    data = json.loads(CliRunner().invoke(main, args + ["--format", "json"]).stdout)
    keys = Store(tmp_path).stored_keys()
    assert {r["run_key"] for r in rows} == {r["run_key"] for r in data} == keys
    assert data[0]["wall_time"] == pytest.approx(float(rows[0]["wall_time"]), rel=1e-12)
    assert {"verified", "solved", "f", "n_grad", "iterations", "stored"} <= set(data[0])
    assert [r["stored"] for r in data] == [True, True]  # the json run found them stored


def test_the_summary_counts_every_requested_run_and_prints_no_nan(tmp_path):
    base = ["run", "-p", "rosenbrock-box", "-s", "test-good", "--out", str(tmp_path)]
    first = CliRunner().invoke(main, base)
    assert "solved 1/1, verified 1/1" in first.output
    more = CliRunner().invoke(main, base + ["--seeds", "3"])
    assert "1 run(s) already stored" in more.output
    assert "solved 3/3, verified 3/3" in more.output and "*" in more.output
    again = CliRunner().invoke(main, base + ["--seeds", "3"])  # all stored: still a summary
    assert "solved 3/3, verified 3/3" in again.output
    assert len(re.findall(r"^rosenbrock-box\s+[0-9a-f]{8}\*", again.output, re.M)) == 3
    failed = CliRunner().invoke(main, ["run", "-p", "hs071", "-s", "test-raise", "--out",
                                       str(tmp_path)])
    assert failed.exit_code == 0 and "solved 0/1, verified 0/1" in failed.output
    assert "nan" not in failed.output.lower()


def test_show_is_a_table_and_plot_takes_the_short_keys_run_prints(tmp_path):
    r = CliRunner().invoke(main, ["run", "-p", "rosenbrock-box", "-p", "hs071", "-s",
                                  "casadi-ipopt", "-s", "test-liar", "--seeds", "2", "--out",
                                  str(tmp_path / "res")])
    short = re.findall(r"^rosenbrock-box\s+([0-9a-f]{8})\s", r.output, re.M)
    assert len(short) == 4
    shown = CliRunner().invoke(main, ["show", str(tmp_path / "res")])
    assert shown.exit_code == 0 and "nan" not in shown.output.lower()
    head = next(ln for ln in shown.output.splitlines() if ln.startswith("problem"))
    for h in ("study", "solver", "runs", "verified", "solved", "median n_grad",
              "median time [s]"):
        assert h in head
    assert re.search(r"rosenbrock-box\s+adhoc\s+test-liar\s+2\s+0\s+0\s+-\s+-", shown.output)
    runs = CliRunner().invoke(main, ["show", str(tmp_path / "res"), "--runs", "--problem",
                                     "rosen*"])
    assert set(re.findall(r"\s([0-9a-f]{8})\s", runs.output)) == set(short)
    png = tmp_path / "run.png"
    plotted = CliRunner().invoke(main, ["plot", short[0], "--results", str(tmp_path / "res"),
                                        "--out", str(png)])
    assert plotted.exit_code == 0, plotted.output
    assert png.stat().st_size > 1000


def test_list_problems_has_headers():
    out = CliRunner().invoke(main, ["list", "problems", "--no-sizes"]).output.splitlines()
    assert out[0].split() == ["problem", "family", "parameters", "(defaults)"]
    assert any(re.match(r"arm-ig\s+ig\s+robot=lwr4, target=0$", ln) for ln in out)
    with_sizes = CliRunner().invoke(main, ["list", "problems"]).output.splitlines()
    assert with_sizes[0].split()[:6] == ["problem", "family", "n", "m", "n_eq", "n_comp"]
    assert any(re.match(r"hs071\s+classic\s+4\s+2\s+1\s+0$", ln) for ln in with_sizes)


def test_the_progress_clock_ticks_while_a_run_is_in_flight():
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=100, color_system=None)
    spec = SimpleNamespace(key="k1", label=lambda: "cartpole-swingup:N=2000 al random#0")
    with RunProgress(2, console=console) as prog:
        prog.started(SimpleNamespace(spec=spec))
        time.sleep(2.3)  # no run finishes: only the refresh thread can move the clock
        screen = buf.getvalue()
        prog.finished({"run_key": "k1"})
    assert "running cartpole-swingup:N=2000 al random#0" in screen
    assert "0:00:02" in screen and "0:00:01" in screen and "0/2" in screen


@needs_script
def test_a_reader_that_stops_early_is_no_error():
    # `true` exits without reading: robobench's first write meets a closed pipe (EPIPE)
    proc = subprocess.run(["bash", "-c", f"set -o pipefail; sleep 0 | '{ROBOBENCH}' list "
                           "problems --no-sizes | true"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_verified_and_solved_columns_print_their_own_values():
    """Issue 10 item 3: the column headed 'verified' printed `solved`; each column shows its
    own stored value (hs071 by SLSQP: verified, but not a solved local solution)."""
    lines = table_lines(RUN_TABLE, ROWS, None, PROBLEM)
    head = lines[0].split()
    cells = lines[4].split()
    assert cells[0] == "hs071"
    assert cells[head.index("verified")] == "yes" and cells[head.index("solved")] == "no"
