"""``robobench report``: read the store, draw every section, write one self-contained page.

Page layout (docs/report.md): an overview (what is in the store, how runs ended, unreadable
fragments), one block per study (sections/study.py), then the registered cross-study sections
in ``order`` (sections/: claims, warm starts against disturbance, inner solvers of the
augmented Lagrangian, warm-start strategies, MPCC formulations, trajectories, robot postures,
scaling, validation, anything another module registers) and the environment last.

A section that finds no matching rows prints one line saying so; a section that raises is
shown as an error box in its place (naming the section and the reason), listed again at the
top of the page, and the rest of the report is still written (``strict=True`` re-raises, for
tests). Unreadable store fragments are counted and listed at the top. :func:`write_report`
returns both lists so that ``robobench report`` exits 1 when either is non-empty: a report
that hides a failure must not look complete. The report never runs a solver and never builds
an NLP: everything comes from the store.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from robobench.bench.store import Store
from robobench.errors import BadInput
from robobench.report import html as H
from robobench.report import profiles as P
from robobench.report import sections as _sections  # noqa: F401  (registers the sections)
from robobench.report.context import ReportContext, slug
from robobench.report.registry import get_section, register_section, registered_sections
from robobench.report.sections.overview import section_overview
from robobench.report.sections.study import study_sections

__all__ = ["ReportContext", "ReportOutcome", "build_report", "register_section",
           "registered_sections", "write_report"]


@dataclass
class ReportOutcome:
    """What a build wrote and what it could not: the CLI's exit code comes from here."""

    index: Path
    failed: list[str] = field(default_factory=list)  # "section 'X' failed: Type: reason"
    unreadable: list[tuple[str, str]] = field(default_factory=list)  # (fragment, reason)

    @property
    def complete(self) -> bool:
        return not self.failed and not self.unreadable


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
        return H.error_box(f"This section ({title}) could not be drawn", [msg])
    return body if body else H.nodata(f"No runs in the store match this section ({title}).")


def _study_order(studies: Iterable[str]) -> list[str]:
    return sorted(studies, key=lambda s: (s == "adhoc", s))


def build_report(results_dir: str | Path, out_dir: str | Path, *, strict: bool = False,
                 jobs: int = 1) -> Path:
    """Read the store at ``results_dir`` and write ``out_dir``/index.html; return its path.

    :func:`write_report` does the work and also says which sections failed.
    """
    return write_report(results_dir, out_dir, strict=strict, jobs=jobs).index


def _pool(jobs: int) -> Executor | None:
    """Worker processes that save the figures (matplotlib drawing is most of a report's time
    and is independent per figure); None for jobs <= 1: everything in this process."""
    if jobs <= 1:
        return None
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork"))


def write_report(results_dir: str | Path, out_dir: str | Path, *, strict: bool = False,
                 jobs: int = 1, progress: Callable[[str], None] | None = None,
                 svg: bool = True) -> ReportOutcome:
    """Read the store at ``results_dir`` and write ``out_dir``/index.html.

    Also writes every figure as figures/*.png and *.svg, the profile curves as figures/*.csv
    and the tables as tables/*.csv. Raises BadInput (one line) when there is no store or it
    holds no readable run, and when the output directory cannot be written.
    """
    root = Path(results_dir)
    out = Path(out_dir)
    if not root.is_dir():
        raise BadInput(f"no results store at {root}: run `robobench run` or `robobench suite` "
                       f"first, or pass --results DIR")
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    store = Store(root)
    raw = store.runs()
    say(f"read {len(raw)} runs ({store.fragment_count()} fragment files) in "
        f"{time.perf_counter() - t0:.1f} s")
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
    pool = _pool(jobs)
    try:
        return _draw(store, runs, root, out, pool, strict, say, problems_runs, svg)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _draw(store: Store, runs: pd.DataFrame, root: Path, out: Path, pool: Executor | None,
          strict: bool, say: Callable[[str], None],
          problems_runs: list[tuple[str, str]], svg: bool = True) -> ReportOutcome:
    """Draw every section (figures saved by ``pool`` when given) and write the page."""
    ctx = ReportContext(store, runs, out, pool=pool)
    ctx.strict = strict
    ctx.svg = svg
    studies = _study_order(runs["study"].unique())
    names = registered_sections()
    total = 1 + len(studies) + len(names)
    step = iter(range(1, total + 1))
    t0 = time.perf_counter()

    def tick(what: str) -> None:
        say(f"[{next(step)}/{total}] {what} ({time.perf_counter() - t0:.1f} s)")

    tick("overview")
    sections = [H.PageSection("overview", "Overview", _run_section(
        ctx, "Overview", section_overview, strict))]
    for study in studies:
        tick(f"study {study}")
        df = runs[runs["study"] == study]
        try:
            sections += study_sections(ctx, study, df)
        except Exception as exc:
            if strict:
                raise
            msg = f"study {study!r} failed: {type(exc).__name__}: {exc}".splitlines()[0]
            ctx.warnings.append(msg)
            sections.append(H.PageSection(slug(f"study-{study}"), f"Study: {study}",
                                          H.error_box(f"This study ({study}) could not be "
                                                      f"drawn", [msg])))
    for name in names:
        s = get_section(name)
        tick(f"section {s.title}")
        sections.append(H.PageSection(slug(f"section-{name}"), s.title,
                                      _run_section(ctx, s.title, s.fn, strict)))

    if ctx.figures_pending():
        say(f"waiting for {ctx.figures_pending()} figure(s) being saved by the workers")
    sections = [H.PageSection(p.anchor, p.title, ctx.resolve(p.body), p.level)
                for p in sections]
    unreadable = problems_runs + [p for p in store.problems if p not in problems_runs]
    preface = H.warning_box(
        f"{len(unreadable)} store fragment(s) could not be read and are left out",
        [f"{Path(f).parent.name}/{Path(f).name}: {reason}" for f, reason in unreadable])
    preface += H.error_box(f"{len(ctx.warnings)} section(s) could not be drawn (the command "
                           f"exits 1)", ctx.warnings)
    meta = (f"Generated {_dt.datetime.now().astimezone().isoformat(timespec='seconds')} from "
            f"{root} · {len(runs)} runs · {runs['study'].nunique()} studies · "
            f"{runs['problem'].nunique()} problems · {len(ctx.configs)} solver configs")
    page = H.page("robobench report", meta, sections, preface)
    index = out / "index.html"
    index.write_text(page, encoding="utf-8")
    manifest = out / "figures" / "MANIFEST.txt"
    manifest.write_text("".join(f"{p.relative_to(out)}\n" for p in ctx.written))
    return ReportOutcome(index, list(ctx.warnings), unreadable)
