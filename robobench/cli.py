"""The ``robobench`` command: run, suite, report, list, show, plot (and the verifier's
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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="robobench")
def main() -> None:
    """robobench: benchmark NLP solvers on robotics problems, with verified results."""
    set_thread_defaults(1)


# --------------------------------------------------------------------------- run
def _rerun_mode(force: bool, failed: bool, timeouts: bool) -> str:
    return "all" if force else "failed" if failed else "timeouts" if timeouts else "none"


def _print_rows(rows: list[dict[str, Any]], title: str) -> None:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=title, show_lines=False)
    for col in ("problem", "solver", "start", "status", "verified", "f", "n_grad", "iter",
                "time [s]"):
        table.add_column(col, justify="right" if col in ("f", "n_grad", "iter", "time [s]")
                         else "left")
    for r in rows:
        f = r.get("f")
        solver = r["solver"] + (f"[{_opts_label(r)}]" if _opts_label(r) else "")
        table.add_row(r["problem"], solver, f"{r['start']}#{r['seed']}", r["status"],
                      "yes" if r.get("solved") else "NO", "" if f is None else f"{f:.6g}",
                      str(r.get("n_grad", "")), str(r.get("iterations", "")),
                      f"{r.get('wall_time') or 0:.3f}")
    console.print(table)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        label = r["solver"] + (f"[{_opts_label(r)}]" if _opts_label(r) else "")
        groups.setdefault((r["problem"], label), []).append(r)
    for (prob, solver), rs in sorted(groups.items()):
        ok = [r for r in rs if r.get("solved")]
        med_g = np.median([r["n_grad"] for r in ok]) if ok else float("nan")
        med_t = np.median([r["wall_time"] for r in ok]) if ok else float("nan")
        click.echo(f"{prob} {solver}: solved {len(ok)}/{len(rs)}, median n_grad {med_g:g}, "
                   f"median time {med_t:.4f} s (solved runs)")


def _opts_label(r: dict[str, Any]) -> str:
    import json

    opts = json.loads(r.get("solver_options") or "{}")
    return ",".join(f"{k}={v}" for k, v in sorted(opts.items()))


def _execute(specs: list[Any], out: str, jobs: int, rerun: str, dask: str | None,
             memory: int, quiet: bool = False) -> list[dict[str, Any]]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from robobench.bench.runner import execute_plan, plan
    from robobench.bench.store import Store

    store = Store(out)
    try:
        store.ensure_writable()
    except OSError as exc:
        raise CliError(f"cannot write results to {out!r}: {exc.strerror or exc}") from None
    p = plan(specs, store, rerun)
    for s, why in p.unavailable:
        click.echo(f"note: {s.solver} unavailable ({why}); its runs are stored as errors",
                   err=True)
    if p.skipped:
        click.echo(f"{len(p.skipped)} run(s) already stored, skipped (use --force to rerun)",
                   err=True)
    if not p.todo:
        return []
    backend = f"dask:{dask}" if dask else "processes"
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), auto_refresh=False,
                  disable=quiet or not sys.stderr.isatty(), transient=True) as prog:
        task = prog.add_task("runs", total=len(p.todo))

        def done(row: dict[str, Any]) -> None:
            prog.update(task, advance=1, description=f"{row['problem'][:30]} {row['solver']}")
            prog.refresh()

        return execute_plan(p.todo, store, jobs=jobs, memory_mb=memory, on_done=done,
                            backend=backend)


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


@main.command()
@click.option("--problem", "-p", "problems", multiple=True, required=True,
              help="problem id, e.g. arm-ig or arm-ig:robot=panda (repeatable)")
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
@_common_exec_options
@guarded
def run(problems: tuple[str, ...], solvers: tuple[str, ...], seeds: int, first_seed: int,
        start: str, options: tuple[str, ...], formulation: str, timeout: float, study: str,
        out: str, jobs: int, dask: str | None, force: bool, rerun_failed: bool,
        rerun_timeouts: bool, memory: int) -> None:
    """Run problems x solvers x starts, verify every result and store it."""
    from robobench.bench.spec import RunSpec, parse_kv
    from robobench.bench.suite import check_formulation, solver_spec
    from robobench.problems import parse_problem_id

    extra = parse_kv(options)
    probs = [parse_problem_id(p)[2] for p in problems]
    solvs = [solver_spec(s, extra) for s in solvers]
    form = check_formulation(formulation)
    seed_list = [0] if start == "reference" else list(range(first_seed, first_seed + seeds))
    specs = [RunSpec(study, p, s, o, form, start, k, timeout=timeout)
             for p in probs for s, o in solvs for k in seed_list]
    rows = _execute(specs, out, jobs, _rerun_mode(force, rerun_failed, rerun_timeouts), dask,
                    memory)
    if rows:
        rows.sort(key=lambda r: (r["problem"], r["solver"], r["seed"]))
        _print_rows(rows, f"{len(rows)} run(s) -> {out}")


@main.command()
@click.argument("name")
@click.option("--timeout", default=None, type=click.FloatRange(0.1),
              help="override the suite's wall-clock limit per run")
@click.option("--dry-run", is_flag=True, help="list the runs without executing them")
@click.option("--only-solver", "only_solvers", multiple=True, metavar="NAME",
              help="run only this solver's runs (repeatable; runs they warm-start from stay)")
@click.option("--only-problem", "only_problems", multiple=True, metavar="GLOB",
              help="run only problems whose name matches (repeatable, e.g. 'mpcc-*')")
@_common_exec_options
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
    rows = _execute(s.specs, out, jobs, _rerun_mode(force, rerun_failed, rerun_timeouts), dask,
                    memory)
    n_ok = sum(bool(r.get("solved")) for r in rows)
    by_status: dict[str, int] = {}
    for r in rows:
        by_status[r["status"]] = by_status.get(r["status"], 0) + 1
    stat = ", ".join(f"{k} {v}" for k, v in sorted(by_status.items()))
    click.echo(f"suite {s.name}: {len(rows)} run(s) in {time.perf_counter() - t0:.1f} s, "
               f"solved (verified) {n_ok}/{len(rows)}" + (f"; status: {stat}" if stat else ""))
    if rows:
        import numpy as np

        over = np.median([r.get("harness_time") or 0.0 for r in rows]) * 1e3
        ver = np.median([r.get("verify_time") or 0.0 for r in rows]) * 1e3
        click.echo(f"harness overhead per run (spawn + verify + store, solve excluded): median "
                   f"{over:.1f} ms, of which verification {ver:.1f} ms")


@main.command()
@click.option("--results", default="results", show_default=True, help="results directory")
@click.option("--out", default="reports", show_default=True, help="report directory")
@guarded
def report(results: str, out: str) -> None:
    """Write reports/index.html (self-contained) and the figures from the store."""
    from robobench.report.build import build_report

    path = build_report(results, out)
    click.echo(f"report written to {path}")


@main.command("list")
@click.argument("what", type=click.Choice(["problems", "solvers", "suites"]))
@click.option("--sizes/--no-sizes", default=True, help="compile problems to show their sizes")
@guarded
def list_cmd(what: str, sizes: bool) -> None:
    """List problems (with sizes), solvers (with availability) or suites."""
    if what == "solvers":
        from robobench.solvers import get_solver, solver_names

        for name in solver_names():
            cls = get_solver(name)
            ok, why = cls.available()
            ver = " ".join(v for v in cls.versions() if v) if ok else ""
            click.echo(f"{name:18s} {'available' if ok else 'unavailable'}  "
                       f"{ver if ok else why}")
    elif what == "suites":
        import tomllib

        from robobench.bench.suite import suite_dir, suite_names

        for name in suite_names():
            desc = tomllib.loads((suite_dir() / f"{name}.toml").read_text()).get(
                "description", "")
            click.echo(f"{name:20s} {desc}")
    else:
        from robobench.problems import build_problem, get_problem_spec, problem_names

        for name in problem_names():
            spec = get_problem_spec(name)
            params = ",".join(f"{k}={p.default}" for k, p in spec.params.items())
            size = ""
            if sizes:
                m = build_problem(name).meta
                size = f"n={m.n} m={m.m} eq={m.n_eq} comp={m.n_comp}"
            click.echo(f"{name:22s} {spec.family:8s} {size:30s} {params}")


@main.command()
@click.argument("results", default="results")
@guarded
def show(results: str) -> None:
    """Summarise a store: runs per study, problem and solver, solved/total."""
    from pathlib import Path

    from robobench.bench.store import Store
    from robobench.errors import BadInput

    if not Path(results).is_dir():
        raise BadInput(f"no results directory {results!r}")
    store = Store(results)
    df = store.runs()
    for path, why in store.problems:
        click.echo(f"warning: skipped unreadable fragment {path}: {why}", err=True)
    if df.empty:
        click.echo(f"{results}: no runs stored")
        return
    click.echo(f"{results}: {len(df)} run(s), {df['problem'].nunique()} problem(s), "
               f"{df['solver'].nunique()} solver(s)")
    g = df.groupby(["study", "problem", "solver"], dropna=False)
    summary = g.agg(runs=("run_key", "size"), solved=("solved", "sum"),
                    med_n_grad=("n_grad", "median"), med_time=("wall_time", "median"))
    click.echo(summary.to_string())


@main.command()
@click.argument("run_key")
@click.option("--results", default="results", show_default=True)
@click.option("--out", default=None, help="output PNG (default reports/run-KEY.png)")
@guarded
def plot(run_key: str, results: str, out: str | None) -> None:
    """Plot a stored run (trajectory problems: end effector and contact forces against time)."""
    from robobench.report.runplot import plot_run

    path = plot_run(results, run_key, out)
    click.echo(f"plot written to {path}")


def _register_verifier_commands() -> None:
    from robobench.cli_verify import bench_verify, reverify

    main.add_command(reverify)
    main.add_command(bench_verify)


_register_verifier_commands()

if __name__ == "__main__":
    main()
