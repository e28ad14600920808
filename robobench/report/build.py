"""``robobench report``: read the store, draw every section, write one self-contained page.

Page layout (docs/report.md): an overview (what is in the store, how runs ended, unreadable
fragments), one section per study (success table, cost table, gradient evaluations per solver
as in the study's Figs 3.3/3.4, performance and data profiles, convergence curves), then the
registered cross-study sections in ``order`` (warm starts against disturbance, inner solvers of
the augmented Lagrangian, warm-start strategies, MPCC formulations, trajectories, anything
another module registers) and the environment last.

A section that finds no matching rows prints one line saying so; a section that raises is
reported in a warning box and the rest of the report is still written (``strict=True``
re-raises, for tests). The report never runs a solver and never builds a problem: everything
comes from the store.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from robobench.bench.store import Store
from robobench.errors import BadInput
from robobench.report import figures as F
from robobench.report import html as H
from robobench.report import profiles as P
from robobench.report import tables as T

#: a section renders the context into an HTML fragment; None or "" means "no data"
SectionFn = Callable[["ReportContext"], "str | None"]

#: modules that register sections when imported (an absent module is skipped)
SECTION_MODULES: tuple[str, ...] = ("robobench.report.trajectories", "robobench.report.claims")

#: above this many problems a study's per-problem figures get one panel per problem *name*
MAX_PANELS = 16


@dataclass
class _Section:
    name: str
    fn: SectionFn
    title: str
    order: float


_SECTIONS: dict[str, _Section] = {}


def register_section(name: str, fn: SectionFn, *, title: str | None = None,
                     order: float | None = None) -> None:
    """Add (or replace) a cross-study section of the report.

    ``fn(ctx)`` returns an HTML fragment built with the context's helpers (``ctx.figure``,
    ``ctx.table``, ``ctx.note``) or None when it has nothing to show. Registering an existing
    name replaces its function and keeps its title and place unless given: the trajectory
    module replaces the ``"trajectories"`` placeholder this way. Default order 500 puts a new
    section after the built-in study sections and before the environment (1000).
    """
    old = _SECTIONS.get(name)
    _SECTIONS[name] = _Section(
        name, fn, title or (old.title if old else name.replace("-", " ").capitalize()),
        order if order is not None else (old.order if old else 500.0))


def registered_sections() -> list[str]:
    """Names of the registered sections, in page order."""
    return [s.name for s in sorted(_SECTIONS.values(), key=lambda s: (s.order, s.name))]


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "x"


class ReportContext:
    """What a section sees: the runs, lazy traces and heavy columns, and output helpers.

    ``runs`` is the normalised frame (profiles.normalize_runs: ``config``, ``inner``, ``warm``
    added). Figures and CSVs written through the helpers are recorded so that the next build
    removes exactly them before writing its own (nothing else in the output dir is touched).
    """

    def __init__(self, store: Store, runs: pd.DataFrame, out_dir: Path):
        self.store = store
        self.runs = runs
        self.out_dir = out_dir
        self.fig_dir = out_dir / "figures"
        self.table_dir = out_dir / "tables"
        self.written: list[Path] = []
        self.warnings: list[str] = []
        self.configs: list[str] = sorted(runs["config"].unique())
        self.colors: dict[str, str] = F.palette(self.configs)
        self._fig_no = 0
        self._stems: set[tuple[str, str]] = set()
        self._traces: pd.DataFrame | None = None
        self._heavy: pd.DataFrame | None = None

    # ------------------------------------------------------------------ data
    def traces(self, keys: Iterable[str] | None = None) -> pd.DataFrame:
        """Trace rows of the given runs (all stored runs' traces are read once, on demand)."""
        if self._traces is None:
            self._traces = self.store.traces(list(self.runs["run_key"]))
        if keys is None:
            return self._traces
        return self._traces[self._traces["run_key"].isin(set(keys))]

    def runs_heavy(self) -> pd.DataFrame:
        """The runs with their x / lam_g / lam_x / x0 list columns (for trajectory figures)."""
        if self._heavy is None:
            heavy = self.store.runs(heavy=True)
            self._heavy = heavy.merge(self.runs[["run_key", "config"]], on="run_key",
                                      how="left")
        return self._heavy

    # ------------------------------------------------------------------ output
    def _unique(self, name: str, kind: str) -> str:
        """A file stem not yet used for this kind of file ('fig' or a CSV directory)."""
        stem, i = _slug(name), 2
        while (kind, stem) in self._stems:
            stem, i = f"{_slug(name)}-{i}", i + 1
        self._stems.add((kind, stem))
        return stem

    def figure(self, fig: Figure | None, name: str, caption: str, n_runs: int) -> str:
        """Save ``fig`` as figures/<name>.png and .svg and return its captioned HTML.

        The caption always ends with the number of runs behind the figure.
        """
        if fig is None:
            return H.nodata(f"Nothing to draw for {name}.")
        stem = self._unique(name, "fig")
        png = F.save_figure(fig, self.fig_dir / stem)
        self.written += [self.fig_dir / f"{stem}.png", self.fig_dir / f"{stem}.svg"]
        self._fig_no += 1
        text = f"{caption.rstrip()} Based on {n_runs} run{'s' if n_runs != 1 else ''}."
        return H.figure(png, text, self._fig_no,
                        [f"figures/{stem}.png", f"figures/{stem}.svg"])

    def csv(self, df: pd.DataFrame, name: str, where: str = "tables") -> str:
        """Write ``df`` to <where>/<name>.csv; return its path relative to the page."""
        d = self.fig_dir if where == "figures" else self.table_dir
        d.mkdir(parents=True, exist_ok=True)
        stem = self._unique(name, d.name)
        path = d / f"{stem}.csv"
        df.to_csv(path, index=False)
        self.written.append(path)
        return f"{d.name}/{stem}.csv"

    def table(self, df: pd.DataFrame, caption: str = "", csv_name: str | None = None,
              csv_frame: pd.DataFrame | None = None) -> str:
        """An HTML table; with ``csv_name`` also a CSV (of ``csv_frame`` if given, the
        numbers behind a formatted table) named in the caption."""
        if csv_name is not None and not df.empty:
            rel = self.csv(csv_frame if csv_frame is not None else df, csv_name)
            caption = f"{caption} CSV: {rel}".strip()
        return H.table(df, caption)

    @staticmethod
    def note(text: str) -> str:
        return H.paragraph(text)

    @staticmethod
    def nodata(text: str) -> str:
        return H.nodata(text)


# ---------------------------------------------------------------------------- helpers
def _add_panels(df: pd.DataFrame) -> pd.DataFrame:
    """``panel``: the problem id, or name/robot when there are too many problems to draw."""
    df = df.copy()
    if df["problem"].nunique() > MAX_PANELS:
        robot = df["robot"].where(df["robot"] != "", "")
        df["panel"] = df["problem_name"] + np.where(robot != "", " (" + robot + ")", "")
    else:
        df["panel"] = df["problem"]
    return df


def _starts(df: pd.DataFrame) -> str:
    return ", ".join(sorted(df["start"].unique())) or "none"


def _counts_label(t: pd.DataFrame) -> dict[str, str]:
    """'solved a/b' per config of a metric matrix (finite entries over instances)."""
    n = len(t)
    return {c: f"{int(np.isfinite(t[c]).sum())}/{n}" for c in t.columns}


def _profile_block(ctx: ReportContext, df: pd.DataFrame, stem: str, what: str) -> str:
    """Performance profiles on wall time and n_grad, and the data profile on n_grad."""
    configs = [c for c in ctx.configs if c in set(df["config"])]
    parts = []
    n_pairs = len(P.dedupe(df))  # runs behind a profile: one per (instance, config)
    for metric, label in (("wall_time", "wall time"), ("n_grad", "gradient evaluations")):
        t = P.metric_matrix(df, metric, configs=configs)
        if t.empty:
            parts.append(H.nodata(f"No instances for a profile on {label}."))
            continue
        curves = P.performance_profile(t)
        ratios = P.performance_ratios(t).reset_index().melt(
            id_vars=list(P.INSTANCE_COLS), var_name="config", value_name="ratio")
        rel_c = ctx.csv(curves, f"{stem}-perf-{metric}", "figures")
        rel_r = ctx.csv(ratios, f"{stem}-perf-{metric}-ratios", "figures")
        missing = int(len(t) * len(t.columns) - n_pairs)
        fig = F.profile_figure(curves, "tau", "rho", "log2(τ)  (ratio to the best config)",
                               "fraction of instances ρ(τ)", ctx.colors, log2_x=True,
                               title=f"Performance profile: {label}",
                               counts=_counts_label(t))
        cap = (f"Dolan–Moré performance profile on {label} for {what}: {len(t)} instances "
               f"(problem, formulation, start, seed, disturbance) × {len(t.columns)} configs; "
               f"unsolved runs{f' and {missing} pairs never run' if missing > 0 else ''} "
               f"are at τ = ∞ (legend: solved/instances). Curve data: {rel_c}; ratios: {rel_r}.")
        parts.append(ctx.figure(fig, f"{stem}-perf-{metric}", cap, n_pairs))
    traces = ctx.traces(df["run_key"])
    t = P.data_profile_times(df, traces, tau=1e-3, configs=configs)
    if t.empty:
        parts.append(H.nodata("No instances for a data profile."))
    else:
        curves = P.data_profile(t)
        rel = ctx.csv(curves, f"{stem}-data-n_grad", "figures")
        rel_t = ctx.csv(t.reset_index().melt(id_vars=list(P.INSTANCE_COLS), var_name="config",
                                             value_name="n_grad_to_tau"),
                        f"{stem}-data-n_grad-budgets", "figures")
        with_trace = int((df["trace_rows"].fillna(0) > 0).sum())
        fig = F.profile_figure(curves, "budget", "d",
                               "budget k (gradient evaluations)",
                               "fraction of instances d(k)", ctx.colors, log2_x=False,
                               title="Data profile: gradient evaluations, τ = 1e-3",
                               counts=_counts_label(t))
        cap = (f"Moré–Wild data profile (τ = 1e-3) on gradient evaluations for {what}: "
               f"{len(t)} instances; an instance is solved within k when a solved run reaches "
               f"f ≤ f_L + τ(f(x0) − f_L) at a feasible trace row after ≤ k gradient "
               f"evaluations (definition in docs/report.md); {with_trace} of the runs have "
               f"traces. Curve data: {rel}; per-instance budgets: {rel_t}.")
        parts.append(ctx.figure(fig, f"{stem}-data-n_grad", cap, n_pairs))
    return "".join(parts)


# ---------------------------------------------------------------------------- study sections
def study_sections(ctx: ReportContext, study: str, df: pd.DataFrame) -> list[H.PageSection]:
    """The per-study block: tables, Figs 3.3/3.4, profiles, convergence curves."""
    stem = f"study-{study}"
    anchor = _slug(stem)
    df = _add_panels(df)
    out = [H.PageSection(anchor, f"Study: {study}", H.paragraph(
        f"{len(df)} runs, {df['problem'].nunique()} problems, {df['config'].nunique()} solver "
        f"configs, starts: {_starts(df)}. A run counts as solved only when robobench's own "
        f"check verified it (and, for MPCCs, its complementarity and objective)."))]

    succ = T.success_matrix(df, "problem", "config")
    body = ctx.table(succ, "Solved/total runs per problem (rows) and solver config (columns).",
                     csv_name=f"{stem}-success")
    m = T.metrics_table(df, ("problem", "config"))
    body += ctx.table(T.display_metrics(m), "Cost over solved runs per problem and config: "
                      "median gradient evaluations, median wall time (min–max), shifted "
                      "geometric means (time shift 10 ms, n_grad shift 10). 'claimed, "
                      "unsolved': the solver reported success but the run is not solved.",
                      csv_name=f"{stem}-metrics", csv_frame=m)
    overall = T.metrics_table(df, ("config",))
    body += ctx.table(T.display_metrics(overall, ("config",)),
                      "Over all problems of the study (means over different solved subsets "
                      "are not comparable: see the profiles).")
    out.append(H.PageSection(f"{anchor}-tables", "Success and cost", body, 3))

    cold = df[df["start"] != "warm"]
    if cold.empty:
        body = H.nodata("No runs from cold (reference or random) starts in this study.")
    else:
        n_bad = int((~cold["solved"]).sum())
        fig = F.strip_box(cold, "n_grad", "config", "panel", ctx.colors,
                          [c for c in ctx.configs if c in set(cold["config"])])
        body = ctx.figure(fig, f"{stem}-grads",
                          f"Gradient evaluations per solver config, one panel per problem "
                          f"(starts: {_starts(cold)}), log scale. Dots and boxes: the "
                          f"{len(cold) - n_bad} solved runs; red crosses above each panel: "
                          f"the {n_bad} unsolved runs, counted over each config.",
                          len(cold))
    out.append(H.PageSection(f"{anchor}-grads", "Gradient evaluations per solver", body, 3))

    out.append(H.PageSection(f"{anchor}-profiles", "Performance and data profiles",
                             _profile_block(ctx, df, stem, f"study {study}"), 3))

    picks = F.pick_median_runs(df, ("panel", "config"))
    traces = ctx.traces(picks["run_key"]) if not picks.empty else ctx.traces([])
    fig = F.convergence_figure(picks, traces, ctx.colors, "panel")
    if fig is None:
        body = H.nodata("No stored traces for this study's runs.")
    else:
        n_panels = picks["panel"].nunique()
        shown = min(n_panels, 8)
        body = ctx.figure(fig, f"{stem}-convergence",
                          f"Primal and dual infeasibility against cumulative gradient "
                          f"evaluations for the median run (by n_grad, among solved runs) of "
                          f"each config on {shown} of {n_panels} problems; dashed: the config "
                          f"solved no run there (median unsolved run shown). Infeasibilities "
                          f"as logged by each solver; zero is drawn at 1e-16.",
                          int(len(picks[picks["panel"].isin(
                              sorted(picks["panel"].unique())[:8])])))
    out.append(H.PageSection(f"{anchor}-convergence", "Convergence curves", body, 3))
    return out


# ---------------------------------------------------------------------------- built-in sections
def section_overview(ctx: ReportContext) -> str:
    df = ctx.runs
    rows = []
    for study, g in df.groupby("study"):
        rows.append((study, len(g), g["problem"].nunique(), g["config"].nunique(),
                     T.fraction(g["solved"].sum(), len(g)), _starts(g)))
    studies = pd.DataFrame(rows, columns=["study", "runs", "problems", "configs", "solved",
                                          "starts"])
    body = ctx.table(studies, "Studies in the store.")
    body += ctx.table(T.status_table(df, "config"),
                      "How runs ended, per solver config: the solver's own status, then "
                      "robobench's verdicts (verified by the KKT check; solved: verified and, "
                      "for MPCCs, complementarity and objective).", csv_name="status")
    claimed = df[df["status"].isin(T.CLAIMS) & ~df["solved"]]
    if len(claimed):
        body += H.paragraph(f"{len(claimed)} runs claimed success (converged/acceptable) but "
                            f"are not solved by robobench's check; they count as unsolved.")
    return body


def section_warm_start(ctx: ReportContext) -> str | None:
    """Median gradient evaluations per config against the disturbance of warm-started runs."""
    df = ctx.runs[ctx.runs["start"] == "warm"]
    if df.empty:
        return None
    fig = F.metric_vs_disturbance(df, "config", ctx.colors)
    body = ctx.figure(fig, "warm-start-n_grad",
                      "Warm starts: median gradient evaluations over solved runs against the "
                      "disturbance d of the cost (log axes), per solver config (solver + "
                      "options); hollow markers: some runs at that d unsolved.",
                      int((df["disturbance"] > 0).sum()))
    m = T.metrics_table(df, ("problem", "config", "disturbance"))
    body += ctx.table(T.display_metrics(m, ("problem", "config", "disturbance")),
                      "Warm-started runs per problem, config and disturbance.",
                      csv_name="warm-start-metrics", csv_frame=m)
    return body


def section_inner(ctx: ReportContext) -> str | None:
    """The augmented Lagrangian's inner solvers compared (grouped by the 'inner' option)."""
    df = ctx.runs[(ctx.runs["solver"] == "al") & (ctx.runs["inner"] != "")]
    if df.empty:
        return None
    df = _add_panels(df)
    inners = sorted(df["inner"].unique())
    colors = F.palette(inners)
    body = ctx.table(T.success_matrix(df, ["problem", "start"], "inner"),
                     "Solved/total runs of solver 'al' per problem and start, by inner solver.")
    cold = df[df["start"] != "warm"]
    if len(cold):
        body += ctx.figure(F.strip_box(cold, "n_grad", "inner", "panel", colors, inners),
                           "inner-n_grad",
                           f"Gradient evaluations of the augmented Lagrangian by inner solver "
                           f"(starts: {_starts(cold)}); red crosses: unsolved runs "
                           f"({int((~cold['solved']).sum())}).", len(cold))
    warm = df[df["start"] == "warm"]
    if (warm["disturbance"] > 0).any():
        body += ctx.figure(F.metric_vs_disturbance(warm, "inner", colors), "inner-warm",
                           "Warm-started augmented Lagrangian by inner solver: median gradient "
                           "evaluations over solved runs against the disturbance d.",
                           int((warm["disturbance"] > 0).sum()))
    m = T.metrics_table(df, ("problem", "inner"))
    body += ctx.table(T.display_metrics(m, ("problem", "inner")),
                      "Cost over solved runs by inner solver.", csv_name="inner-metrics",
                      csv_frame=m)
    return body


def section_warm_strategy(ctx: ReportContext) -> str | None:
    """Warm-start strategies compared (grouped by the 'warm' option, per solver)."""
    df = ctx.runs[ctx.runs["warm"] != ""].copy()
    if df.empty:
        return None
    multi = df["solver"].nunique() > 1
    df["strategy"] = (df["solver"] + ":" + df["warm"]) if multi else df["warm"]
    groups = sorted(df["strategy"].unique())
    colors = F.palette(groups)
    body = ""
    if (df["disturbance"] > 0).any():
        body += ctx.figure(F.metric_vs_disturbance(df, "strategy", colors), "warm-strategy",
                           "Warm-start strategies: median gradient evaluations over solved "
                           "runs against the disturbance d; hollow markers: some runs at that "
                           "d unsolved.", int((df["disturbance"] > 0).sum()))
    body += ctx.table(T.success_matrix(df, ["problem", "disturbance"], "strategy"),
                      "Solved/total runs per problem and disturbance, by warm-start strategy.",
                      csv_name="warm-strategy-success")
    m = T.metrics_table(df, ("problem", "strategy"))
    body += ctx.table(T.display_metrics(m, ("problem", "strategy")),
                      "Cost over solved runs by warm-start strategy.",
                      csv_name="warm-strategy-metrics", csv_frame=m)
    return body


def section_mpcc(ctx: ReportContext) -> str | None:
    """Success on complementarity problems per solver config and formulation."""
    r = ctx.runs
    df = r[(r["family"] == "mpcc") | (r["n_comp"].fillna(0) > 0)]
    if df.empty:
        return None
    body = ctx.table(T.success_matrix(df, "config", "formulation"),
                     "Solved/total MPCC runs per solver config (rows) and complementarity "
                     "formulation (columns); solved = verified, complementarity residual ≤ 1e-6 "
                     "and objective within tolerance of the best known.",
                     csv_name="mpcc-success")
    rows = []
    for (prob, cfg, form), g in df.groupby(["problem", "config", "formulation"]):
        modes = g.loc[g["contact_mode"] != "", "contact_mode"].value_counts()
        rows.append((prob, cfg, form, T.fraction(g["solved"].sum(), len(g)),
                     T.fraction(g["verified"].sum(), len(g)),
                     T.fmt_num(g["mpcc_residual"].median()), T.fmt_num(g["obj_gap"].median()),
                     ", ".join(f"{k} ({v})" for k, v in modes.head(4).items())))
    detail = pd.DataFrame(rows, columns=["problem", "config", "formulation", "solved",
                                         "verified", "median comp. residual",
                                         "median objective gap", "contact modes"])
    body += ctx.table(detail, "Per problem: solved and verified counts, median complementarity "
                      "residual and objective gap over all runs, most frequent contact modes.",
                      csv_name="mpcc-detail")
    return body


def section_trajectories(ctx: ReportContext) -> str | None:
    """Placeholder until the trajectory module registers its own 'trajectories' section."""
    return H.nodata("No trajectory figures: no module has registered the 'trajectories' "
                    "section.")


_ENV_FIRST = ("date", "time", "git", "commit", "host", "cpu", "processor", "machine",
              "platform", "python", "blas", "lapack", "thread", "version")


def _flatten(d: object, prefix: str = "") -> dict[str, str]:
    if isinstance(d, dict):
        out: dict[str, str] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    text = d if isinstance(d, str) else json.dumps(d, default=str)
    return {prefix.rstrip("."): text}


def section_environment(ctx: ReportContext) -> str | None:
    """Versions and machine of every environment capture, and versions recorded per run."""
    envs = ctx.store.environments()
    body = ""
    if envs:
        flat = {eid: _flatten(e) for eid, e in envs.items()}
        keys = sorted({k for f in flat.values() for k in f},
                      key=lambda k: (next((i for i, w in enumerate(_ENV_FIRST)
                                           if w in k.lower()), len(_ENV_FIRST)), k))
        counts = ctx.runs["env_id"].value_counts()
        table = pd.DataFrame({"key": ["runs", *keys]})
        for eid, f in flat.items():
            table[eid] = [str(int(counts.get(eid, 0))), *[f.get(k, "") for k in keys]]
        body += ctx.table(table, "Environment captures (one column per capture id; 'runs': "
                          "runs that reference it).", csv_name="environment")
    else:
        body += H.nodata("No environment captures in the store (env/*.json).")
    cols = [c for c in ("solver", "solver_version", "library_version", "robobench_version",
                        "git_commit", "host", "threads") if c in ctx.runs]
    if cols:
        r = ctx.runs[cols].astype(object).where(ctx.runs[cols].notna(), "").astype(str)
        versions = r.value_counts().rename("runs").reset_index().sort_values(cols)
        body += ctx.table(versions, "Versions recorded in the runs themselves.")
    return body


register_section("warm-start", section_warm_start,
                 title="Warm starts against disturbance", order=200)
register_section("inner", section_inner, title="Inner solvers of the augmented Lagrangian",
                 order=210)
register_section("warm-strategy", section_warm_strategy, title="Warm-start strategies",
                 order=220)
register_section("mpcc", section_mpcc, title="Complementarity (MPCC) formulations", order=230)
register_section("trajectories", section_trajectories, title="Trajectories", order=240)
register_section("environment", section_environment, title="Environment", order=1000)


# ---------------------------------------------------------------------------- entry point
def _load_section_modules() -> None:
    import importlib

    for mod in SECTION_MODULES:
        importlib.import_module(mod)


def _clean_previous(out_dir: Path) -> None:
    """Remove the files the previous build listed in its manifest (and nothing else)."""
    manifest = out_dir / "figures" / "MANIFEST.txt"
    if not manifest.exists():
        return
    for line in manifest.read_text().splitlines():
        p = (out_dir / line.strip()).resolve()
        if line.strip() and out_dir.resolve() in p.parents and p.is_file():
            p.unlink()


def _run_section(ctx: ReportContext, title: str, fn: Callable[[ReportContext], str | None],
                 strict: bool) -> str:
    try:
        body = fn(ctx)
    except Exception as exc:
        if strict:
            raise
        msg = f"section {title!r} failed: {type(exc).__name__}: {exc}".splitlines()[0]
        ctx.warnings.append(msg)
        return H.warning_box("This section could not be drawn", [msg])
    return body if body else H.nodata(f"No runs in the store match this section ({title}).")


def _study_order(studies: Iterable[str]) -> list[str]:
    return sorted(studies, key=lambda s: (s == "adhoc", s))


def build_report(results_dir: str | Path, out_dir: str | Path, *, strict: bool = False) -> Path:
    """Read the store at ``results_dir`` and write ``out_dir``/index.html; return its path.

    Also writes every figure as figures/*.png and *.svg, the profile curves as figures/*.csv
    and the tables as tables/*.csv. Raises BadInput (one line) when there is no store or it
    holds no readable run, and when the output directory cannot be written.
    """
    root = Path(results_dir)
    out = Path(out_dir)
    if not root.is_dir():
        raise BadInput(f"no results store at {root}: run `robobench run` or `robobench suite` "
                       f"first, or pass --results DIR")
    store = Store(root)
    raw = store.runs()
    if raw.empty:
        why = ""
        if store.problems:
            f, reason = store.problems[0]
            why = (f" ({len(store.problems)} unreadable fragment(s), e.g. "
                   f"{Path(f).name}: {reason})")
        raise BadInput(f"results store {root} holds no readable runs{why}".replace("\n", " "))
    problems_runs = list(store.problems)
    runs = P.normalize_runs(raw)
    try:
        out.mkdir(parents=True, exist_ok=True)
        _clean_previous(out)
        (out / "figures").mkdir(exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot write the report to {out}: {exc.strerror or exc}") from None
    _load_section_modules()
    ctx = ReportContext(store, runs, out)

    sections = [H.PageSection("overview", "Overview", _run_section(
        ctx, "Overview", section_overview, strict))]
    for study in _study_order(runs["study"].unique()):
        df = runs[runs["study"] == study]
        try:
            sections += study_sections(ctx, study, df)
        except Exception as exc:
            if strict:
                raise
            msg = f"study {study!r} failed: {type(exc).__name__}: {exc}".splitlines()[0]
            ctx.warnings.append(msg)
            sections.append(H.PageSection(_slug(f"study-{study}"), f"Study: {study}",
                                          H.warning_box("This study could not be drawn",
                                                        [msg])))
    for name in registered_sections():
        s = _SECTIONS[name]
        sections.append(H.PageSection(_slug(f"section-{name}"), s.title,
                                      _run_section(ctx, s.title, s.fn, strict)))

    unreadable = problems_runs + [p for p in store.problems if p not in problems_runs]
    preface = H.warning_box(
        f"{len(unreadable)} store fragment(s) could not be read and are left out",
        [f"{Path(f).parent.name}/{Path(f).name}: {reason}" for f, reason in unreadable])
    preface += H.warning_box("Some sections failed", ctx.warnings)
    meta = (f"Generated {_dt.datetime.now().astimezone().isoformat(timespec='seconds')} from "
            f"{root} · {len(runs)} runs · {runs['study'].nunique()} studies · "
            f"{runs['problem'].nunique()} problems · {len(ctx.configs)} solver configs")
    page = H.page("robobench report", meta, sections, preface)
    index = out / "index.html"
    index.write_text(page, encoding="utf-8")
    manifest = out / "figures" / "MANIFEST.txt"
    manifest.write_text("".join(f"{p.relative_to(out)}\n" for p in ctx.written))
    return index
