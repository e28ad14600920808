"""What the ``robobench`` command prints: tables that fit the terminal, plain text in a log,
CSV and JSON for programs.

``--format table`` (the default) lays columns out by hand rather than with rich's Table,
because rich truncates a column it cannot fit (``cartp…``, ``conve…``), and a benchmark's
numbers must never be cut. The rules:

- piped or redirected (stdout is not a terminal): one line per row, every column at its full
  width, plain text, nothing wrapped (a log line is self-contained and grep-able);
- on a terminal: the same, if it fits. Otherwise the long column the caller names (the problem
  id) becomes a title line above its group of rows, and if the rest still does not fit, it is
  printed in blocks of columns, the key repeated in each (pandas' wide-frame layout: at 80
  columns a run table is key, solver, start, status, verified, solved / key, f, n_grad, iter,
  time [s]). Inside a block, the columns marked ``wrap`` (solver options) wrap at spaces,
  commas, '[' and hyphens, headers wrap at their spaces (``time`` over ``[s]``) and the gap
  narrows to one space. Numbers are never wrapped or cut: a table that still does not fit
  runs past the edge rather than lose a digit.

``--format csv`` and ``--format json`` write the machine names and full values (full run keys,
floats unrounded, NaN as empty / null).
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
import sys
import textwrap
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import click

FORMATS = ("table", "csv", "json")
#: characters of a run key shown in tables (``robobench plot`` takes any prefix of >= 6)
SHORT_KEY = 8


@dataclass(frozen=True)
class Column:
    """One output column: its header (with units), machine name, value and table text."""

    header: str
    field: str
    value: Callable[[dict[str, Any]], Any]
    text: Callable[[dict[str, Any]], str] | None = None
    align: str = "left"          # "left" or "right"
    wrap: bool = False           # may wrap on a narrow terminal (long text, never numbers)

    def cell(self, row: dict[str, Any]) -> str:
        if self.text is not None:
            return self.text(row)
        return fmt_value(self.value(row))


def is_missing(v: Any) -> bool:
    return v is None or isinstance(v, float) and math.isnan(v)


def fmt_value(v: Any) -> str:
    """A cell's text: floats to 6 significant digits, booleans yes/no, missing as '-'."""
    if is_missing(v):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def fmt_seconds(t: Any) -> str:
    """Seconds to 3 significant digits, whole seconds from 100 s on (no 1.23e+03)."""
    if is_missing(t):
        return "-"
    t = float(t)
    return f"{t:.0f}" if abs(t) >= 100 else f"{t:.3g}"


def short_key(key: Any) -> str:
    return str(key or "")[:SHORT_KEY]


# ------------------------------------------------------------------------------------ layout
def _tokens_min(text: str) -> int:
    """Width of the longest piece ``text`` can be wrapped into (no piece is ever cut)."""
    return max((len(w) for w in _wrap(text, 1)), default=0)


def _wrap(text: str, width: int) -> list[str]:
    """Wrap at spaces, after hyphens, commas and '['; a longer word stays whole."""
    spaced = text.replace(",", ", ").replace("[", "[ ")
    lines = textwrap.wrap(spaced, max(1, width), break_long_words=False,
                          break_on_hyphens=True) or [""]
    return [ln.replace(", ", ",").replace("[ ", "[") for ln in lines]


def _header_lines(header: str, width: int) -> list[str]:
    return textwrap.wrap(header, max(1, width), break_long_words=False) or [""]


def layout(columns: Sequence[Column], rows: Sequence[dict[str, Any]],
           width: int | None) -> tuple[list[int], int]:
    """Column widths and the gap between columns for ``width`` (None: unlimited)."""
    cells = [[c.cell(r) for c in columns] for r in rows]
    natural = [max([len(c.header)] + [len(row[j]) for row in cells])
               for j, c in enumerate(columns)]
    widths, gap = list(natural), 2

    def total() -> int:
        return sum(widths) + gap * (len(widths) - 1)

    if width is None or total() <= width:
        return widths, gap
    gap = 1
    # headers wrap at spaces: a column is then as wide as its widest cell or header word
    for j, c in enumerate(columns):
        if total() <= width:
            break
        words = max(len(w) for w in c.header.split()) if c.header.strip() else 0
        widths[j] = max([words] + [len(row[j]) for row in cells])
    # wrap the long-text columns, the widest first, never below their longest word
    floor = [max([widths[j] if not c.wrap else 0]
                 + ([max(len(w) for w in c.header.split())] if c.wrap and c.header.strip()
                    else [])
                 + [_tokens_min(row[j]) for row in cells if c.wrap])
             for j, c in enumerate(columns)]
    while total() > width:
        j = max((j for j, c in enumerate(columns) if c.wrap and widths[j] > floor[j]),
                key=lambda j: widths[j], default=None)
        if j is None:
            break
        widths[j] = max(floor[j], widths[j] - (total() - width))
    return widths, gap


def render_table(columns: Sequence[Column], rows: Sequence[dict[str, Any]],
                 width: int | None = None) -> tuple[list[str], list[list[str]]]:
    """The table as (header lines ending with a rule, one list of lines per row)."""
    widths, gap = layout(columns, rows, width)
    sep = " " * gap

    def line(parts: list[list[str]]) -> list[str]:
        height = max(len(p) for p in parts)
        out = []
        for i in range(height):
            cells = []
            for j, c in enumerate(columns):
                t = parts[j][i] if i < len(parts[j]) else ""
                cells.append(t.rjust(widths[j]) if c.align == "right" else t.ljust(widths[j]))
            out.append(sep.join(cells).rstrip())
        return out

    heads = [_header_lines(c.header, widths[j]) for j, c in enumerate(columns)]
    top = max(len(h) for h in heads)
    heads = [[""] * (top - len(h)) + h for h in heads]  # headers sit on the rule
    header = line(heads) + [sep.join("-" * w for w in widths)]
    body = []
    for r in rows:
        parts = []
        for j, c in enumerate(columns):
            text = c.cell(r)
            parts.append(_wrap(text, widths[j]) if c.wrap and len(text) > widths[j]
                         else [text])
        body.append(line(parts))
    return header, body


def _fits(columns: Sequence[Column], rows: Sequence[dict[str, Any]], width: int,
          natural: bool = False) -> bool:
    """Whether the columns fit ``width`` (``natural``: without wrapping anything)."""
    widths, gap = layout(columns, rows, None if natural else width)
    return sum(widths) + gap * (len(widths) - 1) <= width


def _blocks(columns: Sequence[Column], rows: Sequence[dict[str, Any]],
            width: int) -> list[list[Column]]:
    """Columns split into blocks that each fit ``width``, the first column (the key) repeated
    in every block so that the lines of one row can be matched (pandas' wide-frame layout)."""
    if _fits(columns, rows, width):
        return [list(columns)]
    first, rest = columns[0], list(columns[1:])
    blocks: list[list[Column]] = [[first]]
    for c in rest:  # fill blocks at natural widths; a block of one column may wrap
        if len(blocks[-1]) > 1 and not _fits(blocks[-1] + [c], rows, width, natural=True):
            blocks.append([first])
        blocks[-1].append(c)
    return blocks


def table_lines(columns: Sequence[Column], rows: Sequence[dict[str, Any]],
                width: int | None = None, group: Column | None = None) -> list[str]:
    """The lines of ``--format table`` (see module docstring).

    ``group``: a long column (the problem id) that, when the table would not fit ``width``,
    becomes a title line above each group of rows instead of a column; if the rest still
    does not fit, it is printed in blocks of columns."""
    flat = ([group] if group else []) + list(columns)
    natural, gap = layout(flat, rows, None)
    if width is None or sum(natural) + gap * (len(natural) - 1) <= width or (
            group is None and _fits(flat, rows, width)):
        header, body = render_table(flat, rows, width)
        return header + [ln for row in body for ln in row]
    indent = "  " if group is not None else ""
    inner = width - len(indent)
    rendered = [render_table(b, rows, inner) for b in _blocks(list(columns), rows, inner)]
    titles = [group.cell(r) if group is not None else "" for r in rows]
    out: list[str] = []
    for title in dict.fromkeys(titles):
        if group is not None:
            out += _wrap(title, width)
        for k, (header, body) in enumerate(rendered):
            if k:
                out.append("")
            out += [indent + ln for ln in header]
            out += [indent + ln for t, row in zip(titles, body, strict=True) if t == title
                    for ln in row]
    return out


def terminal_width() -> int | None:
    """The terminal's width when stdout is one (COLUMNS overrides), else None (no limit)."""
    if not sys.stdout.isatty():
        return None
    return shutil.get_terminal_size((100, 24)).columns


def echo(text: str) -> None:
    """A line of prose: wrapped (at spaces and commas) to the terminal, whole when piped."""
    width = terminal_width()
    if width is None or len(text) <= width:
        click.echo(text)
        return
    for i, ln in enumerate(textwrap.wrap(text, width - 4, break_long_words=False,
                                         break_on_hyphens=False)):
        click.echo(("    " if i else "") + ln)


# ------------------------------------------------------------------------------------ output
def _json_value(v: Any) -> Any:
    if is_missing(v):
        return None
    if hasattr(v, "item"):  # numpy scalars
        v = v.item()
    return v


def to_csv(columns: Sequence[Column], rows: Iterable[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c.field for c in columns])
    for r in rows:
        w.writerow(["" if is_missing(v := _json_value(c.value(r))) else v for c in columns])
    return buf.getvalue()


def to_json(columns: Sequence[Column], rows: Iterable[dict[str, Any]]) -> str:
    return json.dumps([{c.field: _json_value(c.value(r)) for c in columns} for r in rows],
                      indent=1, default=str)


def emit(rows: Sequence[dict[str, Any]], fmt: str, table: Sequence[Column],
         machine: Sequence[Column] | None = None, group: Column | None = None,
         width: int | None = None) -> None:
    """Print rows: ``table`` columns as a table (width: the terminal's; unlimited when piped),
    or ``machine`` columns (default: the table's) as CSV or JSON."""
    cols = list(machine) if machine is not None else ([group] if group else []) + list(table)
    if fmt == "csv":
        click.echo(to_csv(cols, rows), nl=False)
    elif fmt == "json":
        click.echo(to_json(cols, rows))
    else:
        for ln in table_lines(table, rows, terminal_width() if width is None else width,
                              group):
            click.echo(ln)


# ------------------------------------------------------------------------------------ runs
def solver_label(r: dict[str, Any]) -> str:
    """``al[inner=lbfgsb,warm=lsq]``: the solver with the options the run was given."""
    opts = json.loads(r.get("solver_options") or "{}")
    inner = ",".join(f"{k}={v}" for k, v in sorted(opts.items()))
    return f"{r['solver']}[{inner}]" if inner else str(r["solver"])


def _get(name: str) -> Callable[[dict[str, Any]], Any]:
    return lambda r: r.get(name)


def _flag(name: str) -> Column:
    """verified / solved: the stored columns, printed as they are (docs/results.md)."""
    return Column(name, name, lambda r: None if r.get(name) is None else bool(r.get(name)))


PROBLEM = Column("problem", "problem", _get("problem"), wrap=True)
RUN_TABLE = [
    Column("key", "run_key", _get("run_key"),
           text=lambda r: short_key(r.get("run_key")) + ("*" if r.get("stored") else "")),
    Column("solver", "solver", solver_label, wrap=True),
    Column("start", "start", lambda r: "reference" if r.get("start") == "reference"
           else f"{r.get('start')}#{r.get('seed')}"),
    Column("status", "status", _get("status")),
    _flag("verified"),
    _flag("solved"),
    Column("f", "f", _get("f"), align="right"),
    Column("n_grad", "n_grad", _get("n_grad"), align="right"),
    Column("iter", "iterations", _get("iterations"), align="right"),
    Column("time [s]", "wall_time", _get("wall_time"), lambda r: fmt_seconds(r.get("wall_time")),
           align="right"),
]
RUN_MACHINE = [
    Column("run_key", "run_key", _get("run_key")),
    Column("study", "study", _get("study")),
    PROBLEM,
    Column("solver", "solver", _get("solver")),
    Column("solver_options", "solver_options", _get("solver_options")),
    Column("formulation", "formulation", _get("formulation")),
    Column("start", "start", _get("start")),
    Column("seed", "seed", _get("seed")),
    Column("status", "status", _get("status")),
    _flag("verified"),
    _flag("solved"),
    Column("f", "f", _get("f")),
    Column("n_grad", "n_grad", _get("n_grad")),
    Column("iterations", "iterations", _get("iterations")),
    Column("wall_time", "wall_time", _get("wall_time")),
    Column("stored", "stored", lambda r: bool(r.get("stored"))),
]


STUDY = Column("study", "study", _get("study"))
SUMMARY_TABLE = [
    STUDY,
    Column("solver", "solver", _get("solver_label"), wrap=True),
    Column("runs", "runs", _get("runs"), align="right"),
    Column("verified", "verified", _get("verified"), align="right"),
    Column("solved", "solved", _get("solved"), align="right"),
    Column("median n_grad", "median_n_grad", _get("median_n_grad"), align="right"),
    Column("median time [s]", "median_wall_time", _get("median_wall_time"),
           lambda r: fmt_seconds(r.get("median_wall_time")), align="right"),
]
SOLVER_TABLE = [
    Column("solver", "solver", _get("solver")),
    Column("available", "available", _get("available")),
    Column("versions (or why unavailable)", "versions", _get("versions"), wrap=True),
]
SUITE_TABLE = [
    Column("suite", "suite", _get("suite")),
    Column("description", "description", _get("description"), wrap=True),
]


def problem_table(sizes: bool) -> list[Column]:
    cols = [Column("problem", "problem", _get("problem")),
            Column("family", "family", _get("family"))]
    if sizes:
        cols += [Column(h, h, _get(h), align="right") for h in ("n", "m", "n_eq", "n_comp")]
    return cols + [Column("parameters (defaults)", "parameters", _get("parameters"), wrap=True)]


def select(df: Any, study: str | None, problem_glob: str | None, solver: str | None) -> Any:
    """The runs of a store DataFrame that match the ``show`` filters."""
    import fnmatch

    if study:
        df = df[df["study"] == study]
    if problem_glob:
        df = df[[fnmatch.fnmatch(p, problem_glob) or fnmatch.fnmatch(p.partition(":")[0],
                                                                     problem_glob)
                 for p in df["problem"]]]
    if solver:
        df = df[df["solver"] == solver]
    return df


def store_summary(df: Any) -> list[dict[str, Any]]:
    """One row per (study, problem, solver with options): counts and medians over solved."""
    rows = []
    records = df.to_dict("records")
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((str(r["study"]), str(r["problem"]), solver_label(r)), []).append(r)
    for (study, problem, label), rs in sorted(groups.items()):
        ok = [r for r in rs if r.get("solved")]
        rows.append({"study": study, "problem": problem, "solver_label": label,
                     "runs": len(rs), "verified": sum(bool(r.get("verified")) for r in rs),
                     "solved": len(ok),
                     "median_n_grad": _median([r.get("n_grad") for r in ok]),
                     "median_wall_time": _median([r.get("wall_time") for r in ok])})
    return rows


def _median(values: list[float]) -> float | None:
    vals = sorted(float(v) for v in values if not is_missing(v))
    if not vals:
        return None
    k = len(vals) // 2
    return vals[k] if len(vals) % 2 else 0.5 * (vals[k - 1] + vals[k])


def summary_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One line per (problem, solver with options): solved and verified counts over every
    requested run (stored ones included), and medians over the solved runs, if any."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((str(r["problem"]), solver_label(r)), []).append(r)
    out = []
    for (prob, solver), rs in sorted(groups.items()):
        ok = [r for r in rs if r.get("solved")]
        ver = sum(bool(r.get("verified")) for r in rs)
        text = f"{prob} {solver}: solved {len(ok)}/{len(rs)}, verified {ver}/{len(rs)}"
        g, t = _median([r.get("n_grad") for r in ok]), _median([r.get("wall_time") for r in ok])
        if ok:
            text += f"; medians of the solved: n_grad {fmt_value(g)}, time {fmt_seconds(t)} s"
        out.append(text)
    return out


# ------------------------------------------------------------------------------------ progress
class RunProgress:
    """The progress bar of ``run`` and ``suite`` (stderr, terminals only): rich's refresh
    thread keeps the elapsed time ticking while a long run is in flight, and the description
    names the runs in flight (started by a local worker, not yet finished)."""

    def __init__(self, total: int, quiet: bool = False, console: Any = None):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        self.console = console or Console(stderr=True)
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(bar_width=20),
                                 MofNCompleteColumn(), TimeElapsedColumn(),
                                 console=self.console, transient=True, refresh_per_second=4,
                                 disable=quiet or not self.console.is_terminal)
        self.total = total
        self.in_flight: dict[str, str] = {}
        self.task: Any = None

    def __enter__(self) -> RunProgress:
        self.progress.start()
        self.task = self.progress.add_task("starting", total=self.total)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.progress.stop()

    def started(self, job: Any) -> None:
        self.in_flight[job.spec.key] = job.spec.label()
        self._describe()

    def finished(self, row: dict[str, Any]) -> None:
        self.in_flight.pop(str(row.get("run_key")), None)
        self.progress.advance(self.task)
        self._describe()

    def _describe(self) -> None:
        labels = list(self.in_flight.values())
        room = max(20, self.console.width - 45)
        if not labels:
            text = "waiting for results"
        else:
            more = f" (+{len(labels) - 1} more)" if len(labels) > 1 else ""
            first = labels[0]
            if len(first) + len(more) > room:
                first = first[: max(10, room - len(more) - 1)] + "…"
            text = f"running {first}{more}"
        self.progress.update(self.task, description=text)
