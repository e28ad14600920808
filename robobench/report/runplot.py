"""``robobench plot RUN_KEY``: the picture of one stored run, drawn from the store alone.

What is drawn depends on the problem's tags, because each kind of problem has its own natural
picture (the same ones the report uses, robotfigs.py):

- a problem tagged ``trajectory`` (arm-two-walls, arm-pick-place, arm-reach): end-effector
  x, y, z and the contact forces against time, with the arm at the contact instants in 3D;
- a problem tagged ``posture`` (arm-ig, quadruped-ig, quadruped-ig-mpcc): the posture in 3D;
- anything else, or a run without a stored solution: its convergence (f, inf_pr, inf_du
  against cumulative gradient evaluations, from the stored trace).

Bad input (no store, unknown or ambiguous key, nothing to draw, unwritable output) raises
:class:`~robobench.errors.BadInput` with one line; the CLI turns it into exit code 2.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from robobench.bench.store import Store
from robobench.errors import BadInput
from robobench.report import figures as F

#: a key prefix shorter than this is refused: it would match by accident as the store grows
MIN_PREFIX = 6


def resolve_key(store: Store, key: str) -> str:
    """The stored run key that ``key`` names: itself, or the one key it is a prefix of."""
    key = key.strip()
    keys = store.stored_keys()
    if key in keys:
        return key
    if len(key) < MIN_PREFIX:
        raise BadInput(f"run key {key!r} is not stored in {store.root} (a prefix needs at "
                       f"least {MIN_PREFIX} characters)")
    matches = sorted(k for k in keys if k.startswith(key))
    if not matches:
        raise BadInput(f"no stored run with key {key!r} in {store.root} "
                       f"({len(keys)} runs stored)")
    if len(matches) > 1:
        shown = ", ".join(matches[:4]) + (", ..." if len(matches) > 4 else "")
        raise BadInput(f"run key prefix {key!r} is ambiguous: {len(matches)} runs match "
                       f"({shown})")
    return matches[0]


def _output_stem(out: str | None, key: str) -> Path:
    """Where to write: ``out`` (a file, its .png/.svg suffix dropped, or an existing
    directory), default reports/run-<key>."""
    if out is None:
        return Path("reports") / f"run-{key}"
    p = Path(out)
    if p.is_dir():
        return p / f"run-{key}"
    return p.with_suffix("") if p.suffix.lower() in (".png", ".svg") else p


def convergence_run_figure(run: Mapping[str, Any], trace: pd.DataFrame) -> Figure | None:
    """f, primal and dual infeasibility against cumulative gradient evaluations (log axes;
    zero drawn at LOG_FLOOR, a row before any gradient at 1), or against the iteration when
    the trace has no gradient counts."""
    if trace.empty:
        return None
    tr = trace.sort_values("row")
    raw = pd.to_numeric(tr["n_grad"], errors="coerce").to_numpy(float)
    by_grad = bool(np.isfinite(raw).any() and np.nanmax(raw) > 1)
    if by_grad:
        x = np.maximum(np.maximum.accumulate(np.nan_to_num(raw)), 1.0)
        xlabel = "cumulative gradient evaluations"
    else:  # e.g. CasADi's IPOPT callback logs iterations but no gradient counts
        x = pd.to_numeric(tr["iteration"], errors="coerce").to_numpy(float)
        xlabel = "iteration (no gradient counts in the trace)"
    fig = F.new_figure(F.WIDTH, 3.6)
    axes = fig.subplots(1, 3)
    f = pd.to_numeric(tr["f"], errors="coerce").to_numpy(float)
    axes[0].plot(x, f, lw=1.4, color="#1f77b4", marker="o", ms=2.5)
    axes[0].set_title("objective f", fontsize=9)
    for ax, col, title in ((axes[1], "inf_pr", "primal infeasibility"),
                           (axes[2], "inf_du", "dual infeasibility")):
        y = np.abs(pd.to_numeric(tr[col], errors="coerce").to_numpy(float))
        ax.plot(x, np.maximum(y, F.LOG_FLOOR), lw=1.4, color="#1f77b4", marker="o", ms=2.5)
        F._log(ax)
        ax.set_title(f"{title} (as logged by the solver)", fontsize=9)
    for ax in axes:
        if by_grad:
            F._log(ax, "x")
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    return fig


def _figure_for(run: Mapping[str, Any], trace: pd.DataFrame) -> tuple[Figure | None, str]:
    """The figure of a run and what it shows (for the message when there is none): by the
    problem's tags (``trajectory``, ``posture``), else its convergence."""
    from robobench.problems.registry import problem_tags
    from robobench.report import rebuild as RB
    from robobench.report import robotfigs as RF

    name = str(run.get("problem_name") or str(run.get("problem", "")).partition(":")[0])
    tags = problem_tags(name)
    title = (f"run {run['run_key']} — {RB.short_problem(str(run['problem']))}\n"
             f"{RB.run_summary(run)}")
    if RB.solution(run) is not None and ("trajectory" in tags or "posture" in tags):
        try:
            d = RB.definition(str(run["problem"]))
        except BadInput as exc:
            raise BadInput(f"run {run['run_key']}: cannot rebuild its problem: {exc}") from None
        if "trajectory" in tags:
            fig = RF.trajectory_figure(run, d, title)
            if fig is not None:
                return fig, "trajectory"
        else:
            fig = RF.posture_figure([run], [d], [""])
            if fig is not None:
                fig.suptitle(title, fontsize=9)
                return fig, "posture"
    fig = convergence_run_figure(run, trace)
    if fig is not None:
        fig.suptitle(title, fontsize=9)
    return fig, "convergence"


def plot_run(results_dir: str, run_key: str, out: str | None = None) -> Path:
    """Draw one stored run and write <stem>.png and <stem>.svg; return the PNG's path.

    ``run_key`` may be a unique prefix of at least MIN_PREFIX characters. Nothing is solved:
    trajectories and postures are rebuilt from the stored x and the problem id.
    """
    root = Path(results_dir)
    if not (root / "runs").is_dir():
        raise BadInput(f"no results store at {root}: run `robobench run` or `robobench suite` "
                       f"first, or pass --results DIR")
    store = Store(root)
    key = resolve_key(store, run_key)
    run = store.read_run(key)
    if run is None:
        reason = store.problems[-1][1] if store.problems else "unreadable"
        raise BadInput(f"run {key} cannot be read from {root}: {reason}")
    trace = store.traces([key])
    fig, kind = _figure_for(run, trace)
    if fig is None:
        raise BadInput(f"run {key} ({run.get('problem')}, status {run.get('status')}) has "
                       f"neither a stored solution nor trace rows: nothing to plot")
    stem = _output_stem(out, key)
    try:
        F.save_figure(fig, stem)
    except OSError as exc:
        raise BadInput(f"cannot write the plot to {stem}.png: {exc.strerror or exc}") from None
    return stem.with_suffix(".png")


__all__ = ["convergence_run_figure", "plot_run", "resolve_key"]
