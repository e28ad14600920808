"""The verifier's commands: ``reverify`` (new verdicts for a stored study) and ``bench-verify``
(how long verification takes). Registered on the ``robobench`` group by cli.py."""

from __future__ import annotations

import click

from robobench.cli import guarded


@click.command()
@click.argument("results", default="results")
@click.option("--problem", "problem_glob", default=None, metavar="GLOB",
              help="only rows whose problem id matches")
@click.option("--csv", "csv_path", default=None, help="write every row's old and new verdict")
@guarded
def reverify(results: str, problem_glob: str | None, csv_path: str | None) -> None:
    """Re-verify stored runs with this version's verifier; print the verdicts that change.

    The store is only read: rows keep x, lam_g and lam_x, so each point is checked again on its
    rebuilt problem."""
    from pathlib import Path

    from robobench.bench.reverify import changes, reverify_store
    from robobench.errors import BadInput

    if not Path(results, "runs").is_dir():
        raise BadInput(f"no results store at {results!r}")
    table = reverify_store(results, problem_glob)
    if table.empty:
        click.echo(f"{results}: no stored rows with a point")
        return
    if csv_path:
        table.drop(columns=[]).to_csv(csv_path, index=False)
    n = len(table)
    click.echo(f"{results}: {n} row(s) with a point re-verified")
    for col, new in (("verified", "new_verified"), ("solved", "new_solved")):
        click.echo(f"  {col}: stored {int(table[col].fillna(False).astype(bool).sum())}/{n}, "
                   f"now {int(table[new].sum())}/{n}")
    so = table.loc[table["new_verified"], "second_order"].value_counts()
    click.echo("  second order at verified points: " +
               ", ".join(f"{k} {v}" for k, v in so.items()))
    ch = changes(table)
    if ch.empty:
        click.echo("no verdict changes")
        return
    click.echo(f"verdict changes ({int(ch['runs'].sum())} row(s)):")
    with __import__("pandas").option_context("display.width", 200, "display.max_colwidth", 60,
                                             "display.max_rows", 500):
        click.echo(ch.to_string(index=False))


@click.command("bench-verify")
@click.option("--problem", "-p", "problems", multiple=True, metavar="ID",
              help="problems to time (default: cartpole-swingup at N=100 and N=1000, i.e. "
                   "n = 1 000 and 10 000, and arm-two-walls:friction=noslip, an MPCC)")
@click.option("--solver", default="ipopt", show_default=True,
              help="the solver whose point is verified")
@click.option("--repeat", default=5, show_default=True, type=click.IntRange(1))
@guarded
def bench_verify(problems: tuple[str, ...], solver: str, repeat: int) -> None:
    """Time kkt.verify on real problems, with and without returned multipliers (medians)."""
    import os

    from robobench.bench.verify_bench import DEFAULT_PROBLEMS
    from robobench.bench.verify_bench import bench_verify as run

    rows = run(problems or DEFAULT_PROBLEMS, solver, repeat)
    load = os.getloadavg()
    click.echo(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; median of "
               f"{repeat} call(s) each")
    click.echo(f"{'problem':36s} {'n':>6s} {'m':>6s} {'multipliers':>11s} {'2nd order':>9s} "
               f"{'median [s]':>10s} {'verified':>8s} {'source':>8s} {'2nd':>10s}")
    for r in rows:
        click.echo(f"{r.problem[:36]:36s} {r.n:6d} {r.m:6d} {r.multipliers:>11s} "
                   f"{'yes' if r.second_order else 'no':>9s} {r.median_s:10.3f} "
                   f"{str(r.verified):>8s} {r.source:>8s} "
                   f"{r.second_order_verdict if r.second_order else '-':>10s}")
    for p in dict.fromkeys(r.problem for r in rows):
        r = next(x for x in rows if x.problem == p)
        click.echo(f"{p}: built in {r.build_s:.1f} s, {solver} {r.solver_status} in "
                   f"{r.solve_s:.1f} s")
