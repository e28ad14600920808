"""The ``robobench`` command: run, suite, report, compact, list, show, plot (and the verifier's
reverify, bench-verify: cli_verify.py).

Bad input (unknown problem, solver, option, parameter, suite; malformed TOML; unwritable
output) prints one line and exits with code 2, never a traceback. Heavy modules (CasADi,
Pinocchio, matplotlib) are imported inside the commands so that ``--help`` is instant.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from functools import wraps
from typing import Any

import click

from robobench.bench.environment import set_thread_defaults

EXIT_BAD_INPUT = 2


class CliError(click.ClickException):
    exit_code = EXIT_BAD_INPUT

    def show(self, file: Any = None) -> None:
        click.echo(f"error: {self.message}", err=True)


def guarded(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn BadInput and OS errors into one-line errors with exit code 2."""

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from robobench.errors import BadInput

        try:
            return fn(*args, **kwargs)
        except click.ClickException:
            raise
        except BadInput as exc:
            raise CliError(str(exc)) from None
        except (PermissionError, FileNotFoundError, NotADirectoryError, IsADirectoryError) as exc:
            raise CliError(f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")) from None
        except BrokenPipeError:  # `robobench show | head`: the reader has seen enough
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(0)
        except KeyboardInterrupt:
            click.echo("interrupted: finished runs are stored; rerun the command to resume",
                       err=True)
            sys.exit(130)
        except Exception as exc:
            if os.environ.get("ROBOBENCH_DEBUG"):
                raise
            click.echo(f"internal error: {type(exc).__name__}: {exc} "
                       "(set ROBOBENCH_DEBUG=1 for the traceback)", err=True)
            sys.exit(1)

    return wrapper


def _load_plugins(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]) -> None:
    """--plugin FILE.py: import each file now, before any problem or solver name is parsed."""
    from robobench.errors import BadInput
    from robobench.plugins import load_file

    for path in values:
        try:
            load_file(path)
        except BadInput as exc:
            raise CliError(str(exc)) from None


plugin_option = click.option(
    "--plugin", multiple=True, metavar="FILE.py", expose_value=False, is_eager=True,
    callback=_load_plugins, help="load problems/solvers from a plugin file (repeatable)")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="robobench")
@plugin_option
def main() -> None:
    """robobench: benchmark NLP solvers on robotics problems, with verified results."""
    set_thread_defaults(1)


# --------------------------------------------------------------------------- run
def _rerun_mode(force: bool, failed: bool, timeouts: bool) -> str:
    return "all" if force else "failed" if failed else "timeouts" if timeouts else "none"


def _execute(specs: list[Any], out: str, jobs: int, rerun: str, dask: str | None,
             memory: int, quiet: bool = False) -> tuple[list[dict[str, Any]], list[Any]]:
    """Plan and run: (rows of the runs executed now, specs skipped as already stored)."""
    from robobench.bench.runner import execute_plan, plan
    from robobench.bench.store import Store
    from robobench.cli_output import RunProgress

    store = Store(out)
    try:
        store.ensure_writable()
    except OSError as exc:
        raise CliError(f"cannot write results to {out!r}: {exc.strerror or exc}") from None
    p = plan(specs, store, rerun, memory_mb=memory)
    for prob in dict.fromkeys(s.problem for s, _, _ in p.unbuilt):
        n = sum(1 for s, _, _ in p.unbuilt if s.problem == prob)
        why = next(w for s, _, w in p.unbuilt if s.problem == prob)
        click.echo(f"warning: {prob}: {why}; its {n} run(s) are stored as failed, not run",
                   err=True)
    for s, why in p.unavailable:
        click.echo(f"note: {s.solver} unavailable ({why}); its runs are stored as errors",
                   err=True)
    if p.skipped:
        click.echo(f"{len(p.skipped)} run(s) already stored, skipped (use --force to rerun)",
                   err=True)
    if not p.todo and not p.unbuilt:
        return [], p.skipped
    backend = f"dask:{dask}" if dask else "processes"
    with RunProgress(len(p.todo) + len(p.unbuilt), quiet) as prog:
        rows = execute_plan(p.todo, store, jobs=jobs, memory_mb=memory, on_done=prog.finished,
                            backend=backend, on_start=prog.started, unbuilt=p.unbuilt)
    return rows, p.skipped


def _stored_rows(out: str, specs: list[Any]) -> list[dict[str, Any]]:
    """The stored rows of skipped specs, marked ``stored`` (they count in the summary)."""
    from robobench.bench.store import Store

    store = Store(out)
    rows = []
    for s in specs:
        row = store.read_run(s.key)
        if row is not None:
            row["stored"] = True
            rows.append(row)
    return rows


def _common_exec_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    opts = [
        click.option("--out", "--results", "out", default="results", show_default=True,
                     help="results directory (parquet store)"),
        click.option("-j", "--jobs", default=1, show_default=True, type=click.IntRange(1, 256),
                     help="parallel worker processes"),
        click.option("--dask", default=None, metavar="ADDRESS",
                     help="run on a dask.distributed scheduler (or local:N for a LocalCluster)"),
        click.option("--force", is_flag=True, help="rerun runs that are already stored"),
        click.option("--rerun-failed", is_flag=True, help="rerun stored runs that failed"),
        click.option("--rerun-timeouts", is_flag=True, help="rerun stored runs that timed out"),
        click.option("--memory", default=8192, show_default=True, type=click.IntRange(0),
                     help="memory cap per run in MB (0: none)"),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


format_option = click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]),
                             default="table", show_default=True,
                             help="table (fits the terminal; plain text when piped), csv, json")


@main.command()
@click.option("--problem", "-p", "problems", multiple=True, required=True,
              help="problem id, e.g. arm-ig, arm-ig:robot=panda or nosbench:FILE.json "
              "(repeatable)")
@click.option("--solver", "-s", "solvers", multiple=True, required=True,
              help="solver, e.g. ipopt or al[inner=lbfgsb] (repeatable)")
@click.option("--seeds", default=1, show_default=True, type=click.IntRange(1),
              help="number of random starts (seeds 0..N-1)")
@click.option("--seed", "first_seed", default=0, show_default=True, type=click.IntRange(0),
              help="first seed")
@click.option("--start", type=click.Choice(["random", "reference"]), default="random",
              show_default=True)
@click.option("--option", "-o", "options", multiple=True, metavar="K=V",
              help="solver option (repeatable), checked against the solver's declared options")
@click.option("--mpcc", "--formulation", "formulation", default="product-eq",
              show_default=True, help="complementarity formulation (product-eq, product-ineq, "
              "scholtes:EPS, lin-fukushima:EPS, fischer-burmeister, relax-homotopy)")
@click.option("--timeout", default=120.0, show_default=True, type=click.FloatRange(0.1),
              help="wall-clock limit per run in seconds")
@click.option("--study", default="adhoc", show_default=True, help="study label in the store")
@format_option
@_common_exec_options
@plugin_option
@guarded
def run(problems: tuple[str, ...], solvers: tuple[str, ...], seeds: int, first_seed: int,
        start: str, options: tuple[str, ...], formulation: str, timeout: float, study: str,
        fmt: str, out: str, jobs: int, dask: str | None, force: bool, rerun_failed: bool,
        rerun_timeouts: bool, memory: int) -> None:
    """Run problems x solvers x starts, verify every result and store it.

    Prints every requested run (those already stored too, their key marked *), then one
    summary line per problem and solver."""
    from robobench.bench.spec import RunSpec, parse_kv
    from robobench.bench.suite import check_formulation, check_pairs_for, solver_spec
    from robobench.cli_output import PROBLEM, RUN_MACHINE, RUN_TABLE, echo, emit, summary_lines
    from robobench.problems import parse_problem_id

    extra = parse_kv(options)
    probs = [parse_problem_id(p)[2] for p in problems]
    solvs = [solver_spec(s, extra) for s in solvers]
    form = check_formulation(formulation)
    check_pairs_for(form, probs)
    seed_list = [0] if start == "reference" else list(range(first_seed, first_seed + seeds))
    specs = [RunSpec(study, p, s, o, form, start, k, timeout=timeout)
             for p in probs for s, o in solvs for k in seed_list]
    done, skipped = _execute(specs, out, jobs, _rerun_mode(force, rerun_failed,
                                                           rerun_timeouts), dask, memory)
    # ordered as requested, by identity fields (a key would rebuild a problem never built)
    order = {(s.problem, s.solver, s.options_json(), s.start, s.seed): i
             for i, s in enumerate(specs)}
    rows = sorted(done + _stored_rows(out, skipped), key=lambda r: order.get(
        (r["problem"], r["solver"], r["solver_options"], r["start"], r["seed"]), 0))
    emit(rows, fmt, RUN_TABLE, RUN_MACHINE, group=PROBLEM)
    if fmt == "table":
        if any(r.get("stored") for r in rows):
            echo("* stored by an earlier command (--force reruns it)")
        for line in summary_lines(rows):
            echo(line)
        echo(f"{len(rows)} run(s) in {out}; `robobench plot KEY --results {out}` draws one")


@main.command()
@click.argument("name")
@click.option("--timeout", default=None, type=click.FloatRange(0.1),
              help="override the suite's wall-clock limit per run")
@click.option("--dry-run", is_flag=True, help="list the runs without executing them")
@click.option("--only-solver", "only_solvers", multiple=True, metavar="NAME",
              help="run only this solver's runs (repeatable; runs they warm-start from stay)")
@click.option("--only-problem", "only_problems", multiple=True, metavar="GLOB",
              help="run only problems whose name or full id matches (repeatable, "
                   "e.g. 'mpcc-*', '*N=500*')")
@_common_exec_options
@plugin_option
@guarded
def suite(name: str, timeout: float | None, dry_run: bool, only_solvers: tuple[str, ...],
          only_problems: tuple[str, ...], out: str, jobs: int, dask: str | None, force: bool,
          rerun_failed: bool, rerun_timeouts: bool, memory: int) -> None:
    """Run a study (robobench/bench/suites/NAME.toml or a path to a TOML file)."""
    import time

    from robobench.bench.suite import filter_specs, load_suite

    s = load_suite(name)
    s.specs = filter_specs(s.specs, only_solvers, only_problems)
    if timeout is not None:
        for spec in s.specs:
            spec.timeout = timeout
    if dry_run:
        for spec in s.specs:
            click.echo(spec.label())
        click.echo(f"{len(s.specs)} run(s)")
        return
    t0 = time.perf_counter()
    rows, skipped = _execute(s.specs, out, jobs, _rerun_mode(force, rerun_failed,
                                                               rerun_timeouts), dask, memory)
    n_ok = sum(bool(r.get("solved")) for r in rows)
    n_ver = sum(bool(r.get("verified")) for r in rows)
    by_status: dict[str, int] = {}
    for r in rows:
        by_status[r["status"]] = by_status.get(r["status"], 0) + 1
    stat = ", ".join(f"{k} {v}" for k, v in sorted(by_status.items()))
    kept = f" ({len(skipped)} more already stored)" if skipped else ""
    click.echo(f"suite {s.name}: {len(rows)} run(s) in {time.perf_counter() - t0:.1f} s{kept}"
               + (f", solved {n_ok}/{len(rows)}, verified {n_ver}/{len(rows)}" if rows else "")
               + (f"; status: {stat}" if stat else ""))
    if rows:
        import numpy as np

        over = np.median([r.get("harness_time") or 0.0 for r in rows]) * 1e3
        ver = np.median([r.get("verify_time") or 0.0 for r in rows]) * 1e3
        click.echo(f"harness overhead per run (spawn + verify + store, solve excluded): median "
                   f"{over:.1f} ms, of which verification {ver:.1f} ms")


@main.command()
@click.option("--results", default="results", show_default=True, help="results directory")
@click.option("--out", default="reports", show_default=True, help="report directory")
@click.option("-j", "--jobs", default=2, show_default=True, type=click.IntRange(1, 64),
              help="worker processes that save the figures (1: all in this process)")
@click.option("--quiet", "-q", is_flag=True, help="no progress lines on stderr")
@click.option("--svg/--no-svg", default=True, show_default=True,
              help="also write every figure as SVG (about a third of the drawing time)")
@guarded
def report(results: str, out: str, jobs: int, quiet: bool, svg: bool) -> None:
    """Write reports/index.html (self-contained) and the figures from the store.

    Exits 1 (after writing everything it can) when a section could not be drawn or a store
    fragment could not be read; both are listed on stderr and at the top of the page."""
    from robobench.report.build import write_report

    res = write_report(results, out, jobs=jobs, svg=svg,
                       progress=None if quiet else lambda m: click.echo(m, err=True))
    for path, why in res.unreadable:
        click.echo(f"warning: skipped unreadable fragment {path}: {why}", err=True)
    for msg in res.failed:
        click.echo(f"error: {msg}", err=True)
    click.echo(f"report written to {res.index}")
    if not res.complete:
        click.echo(f"report incomplete: {len(res.failed)} section(s) failed, "
                   f"{len(res.unreadable)} unreadable fragment(s)", err=True)
        sys.exit(1)


@main.command()
@click.argument("results", default="results")
@guarded
def compact(results: str) -> None:
    """Merge a store's one-run fragments into one pack per kind (runs, traces), so that
    `report` and `show` read two files instead of thousands. Safe to interrupt; a rerun after
    it writes fragments again, which take precedence over the packed rows."""
    import time
    from pathlib import Path

    from robobench.bench.store import Store
    from robobench.errors import BadInput

    if not (Path(results) / "runs").is_dir():
        raise BadInput(f"no results store at {results!r}")
    store = Store(results)
    t0 = time.perf_counter()
    n, removed = store.compact()
    for path, why in store.problems:
        click.echo(f"warning: left unreadable fragment {path} in place: {why}", err=True)
    click.echo(f"{results}: {n} run(s) packed, {removed} fragment(s) merged in "
               f"{time.perf_counter() - t0:.1f} s")


@main.command("list")
@click.argument("what", type=click.Choice(["problems", "solvers", "suites"]))
@click.option("--sizes/--no-sizes", default=True, help="compile problems to show their sizes")
@format_option
@plugin_option
@guarded
def list_cmd(what: str, sizes: bool, fmt: str) -> None:
    """List problems (with sizes), solvers (with availability) or suites."""
    from robobench import cli_output as O

    if what == "solvers":
        from robobench.solvers import get_solver, solver_names

        rows = []
        for name in solver_names():
            cls = get_solver(name)
            ok, why = cls.available()
            rows.append({"solver": name, "available": ok,
                         "versions": " / ".join(v for v in cls.versions() if v) if ok else why})
        O.emit(rows, fmt, O.SOLVER_TABLE)
    elif what == "suites":
        import tomllib

        from robobench.bench.suite import suite_dir, suite_names

        rows = [{"suite": name, "description": tomllib.loads(
            (suite_dir() / f"{name}.toml").read_text()).get("description", "")}
            for name in suite_names()]
        O.emit(rows, fmt, O.SUITE_TABLE)
    else:
        from robobench.problems import build_problem, get_problem_spec, problem_names

        rows = []
        for name in problem_names():
            spec = get_problem_spec(name)
            row = {"problem": name, "family": spec.family,
                   "parameters": ", ".join(f"{k}={p.default}" for k, p in spec.params.items())}
            if sizes:
                m = build_problem(name).meta
                row.update(n=m.n, m=m.m, n_eq=m.n_eq, n_comp=m.n_comp)
            rows.append(row)
        O.emit(rows, fmt, O.problem_table(sizes))


@main.command()
@click.argument("results", default="results")
@click.option("--runs", "per_run", is_flag=True,
              help="one row per run, with its key (default: one row per study, problem, solver)")
@click.option("--study", default=None, help="only this study")
@click.option("--problem", "problem_glob", default=None, metavar="GLOB",
              help="only problems whose id matches, e.g. 'arm-*'")
@click.option("--solver", default=None, help="only this solver")
@format_option
@guarded
def show(results: str, per_run: bool, study: str | None, problem_glob: str | None,
         solver: str | None, fmt: str) -> None:
    """What a store holds: runs per study, problem and solver (solved, verified, medians), or
    with --runs every run with its key."""
    from pathlib import Path

    from robobench import cli_output as O
    from robobench.bench.store import Store
    from robobench.errors import BadInput

    if not Path(results).is_dir():
        raise BadInput(f"no results directory {results!r}")
    store = Store(results)
    df = store.runs()
    for path, why in store.problems:
        click.echo(f"warning: skipped unreadable fragment {path}: {why}", err=True)
    df = O.select(df, study, problem_glob, solver)
    if df.empty:
        click.echo(f"{results}: no runs stored" + (" that match" if study or problem_glob
                                                     or solver else ""))
        return
    if fmt == "table":
        click.echo(f"{results}: {len(df)} run(s), {df['problem'].nunique()} problem(s), "
                   f"{df['solver'].nunique()} solver(s)")
    if per_run:
        rows = df.sort_values(["study", "problem", "solver", "start", "seed"]).to_dict("records")
        O.emit(rows, fmt, [O.STUDY] + O.RUN_TABLE, O.RUN_MACHINE[:-1], group=O.PROBLEM)
    else:
        O.emit(O.store_summary(df), fmt, O.SUMMARY_TABLE, group=O.PROBLEM)
        if fmt == "table":
            click.echo("medians over the solved runs; --runs lists every run with its key "
                       "(robobench plot KEY draws one)")


@main.command()
@click.argument("run_key")
@click.option("--results", default="results", show_default=True)
@click.option("--out", default=None, help="output PNG (default reports/run-KEY.png)")
@plugin_option
@guarded
def plot(run_key: str, results: str, out: str | None) -> None:
    """Plot a stored run, named by its key or a prefix of it (>= 6 characters, as `run` and
    `show --runs` print them); trajectory problems: end effector and contact forces."""
    from robobench.report.runplot import plot_run

    path = plot_run(results, run_key, out)
    click.echo(f"plot written to {path}")


@main.command()
@click.argument("problem")
@click.option("--format", "fmt", type=click.Choice(["nosbench"]), default="nosbench",
              show_default=True, help="file format (nosbench: JSON with CasADi serializations)")
@click.option("--out", "-o", default=None, metavar="FILE",
              help="output file (default: the problem id, made a file name, + .json)")
@plugin_option
@guarded
def export(problem: str, fmt: str, out: str | None) -> None:
    """Write a problem in another tool's format, e.g. robot MPCCs as NOSBENCH files."""
    import re

    from robobench.problems import nosbench
    from robobench.problems.registry import parse_problem_id, problem_definition

    canon = parse_problem_id(problem)[2]
    d = problem_definition(canon)
    path = nosbench.write(d, out or re.sub(r"[^A-Za-z0-9.=,_-]+", "_", canon) + ".json")
    n_comp = 0 if d.comp_G is None else d.comp_G.numel()
    n_g = 0 if d.g is None else d.g.numel()
    click.echo(f"{canon}: wrote {path} (n={d.x.numel()}, constraints={n_g}, "
               f"complementarity pairs={n_comp})")


def _register_verifier_commands() -> None:
    from robobench.cli_verify import bench_verify, reverify

    main.add_command(reverify)
    main.add_command(bench_verify)


_register_verifier_commands()

if __name__ == "__main__":
    main()
