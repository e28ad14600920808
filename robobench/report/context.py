"""What a report section sees: the runs, lazy traces and heavy columns, and output helpers.

Every section (robobench/report/sections/, or one another module registers) receives one
:class:`ReportContext`; it reads the runs from it and writes figures, tables and CSVs only
through its helpers, which escape store strings, number the figures, caption them with their
run counts and record every file written (the next build removes exactly those files).
"""

from __future__ import annotations

import pickle
import re
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, Future
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from robobench.bench.store import Store
from robobench.report import figures as F
from robobench.report import html as H


def slug(text: str) -> str:
    """A lower-case file or anchor name: runs of other characters become one hyphen."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "x"


class ReportContext:
    """The runs of the report and the helpers that turn a section's results into a page.

    ``runs`` is the normalised frame (profiles.normalize_runs: ``config``, ``inner``, ``warm``
    added). Figures and CSVs written through the helpers are recorded so that the next build
    removes exactly them before writing its own (nothing else in the output dir is touched).
    """

    def __init__(self, store: Store, runs: pd.DataFrame, out_dir: Path,
                 pool: Executor | None = None,
                 progress: Callable[[str], None] | None = None):
        self.pool = pool  # figures are saved in its worker processes when given
        self.strict = False  # build.py sets it: a figure that fails in a worker re-raises
        self.svg = True  # also write figures/*.svg (build.py: --no-svg turns it off)
        self.progress = progress
        self._pending: dict[str, tuple[Future[bytes], str, str, int, list[str]]] = {}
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

    def with_x(self, df: pd.DataFrame) -> pd.DataFrame:
        """The rows of ``df`` with the stored x attached (read for these runs only: the
        store's other heavy columns are never scanned for it)."""
        if self._heavy is not None:
            return df.merge(self._heavy[["run_key", "x"]], on="run_key", how="left")
        xs = self.store.runs_table(["run_key", "x"], keys=set(df["run_key"])).to_pandas()
        return df.merge(xs, on="run_key", how="left")

    def tagged(self, tag: str) -> pd.DataFrame:
        """The runs whose problem carries ``tag`` (problems.registry.PROBLEM_TAGS).

        A section finds its problems by what they are, never by a list of names, so that a
        new or plugin problem with the tag joins the section without editing the report.
        """
        from robobench.problems.registry import problem_tags

        names = self.runs["problem_name"].unique()
        keep = {n for n in names if tag in problem_tags(n)}
        return self.runs[self.runs["problem_name"].isin(keep)]

    # ------------------------------------------------------------------ output
    def _unique(self, name: str, kind: str) -> str:
        """A file stem not yet used for this kind of file ('fig' or a CSV directory)."""
        stem, i = slug(name), 2
        while (kind, stem) in self._stems:
            stem, i = f"{slug(name)}-{i}", i + 1
        self._stems.add((kind, stem))
        return stem

    def figure(self, fig: Figure | None, name: str, caption: str, n_runs: int) -> str:
        """Save ``fig`` as figures/<name>.png and .svg and return its captioned HTML.

        The caption always ends with the number of runs behind the figure. With a pool the
        figure is saved by a worker process and the returned HTML is a placeholder that
        :meth:`resolve` replaces once the PNG exists.
        """
        if fig is None:
            return H.nodata(f"Nothing to draw for {name}.")
        stem = self._unique(name, "fig")
        exts = ("png", "svg") if self.svg else ("png",)
        self.written += [self.fig_dir / f"{stem}.{e}" for e in exts]
        self._fig_no += 1
        text = f"{caption.rstrip()} Based on {n_runs} run{'s' if n_runs != 1 else ''}."
        files = [f"figures/{stem}.{e}" for e in exts]
        if self.pool is None:
            png = F.save_figure(fig, self.fig_dir / stem, self.svg)
            return H.figure(png, text, self._fig_no, files)
        self.fig_dir.mkdir(parents=True, exist_ok=True)
        token = f"<!--robobench-figure-{self._fig_no}-->"
        fut = self.pool.submit(F.render_pickled, pickle.dumps(fig), str(self.fig_dir / stem),
                               self.svg)
        self._pending[token] = (fut, stem, text, self._fig_no, files)
        return token

    def resolve(self, html: str) -> str:
        """``html`` with every figure placeholder replaced by its figure (waiting for the
        workers); a figure that could not be saved becomes an error box and a warning."""
        for token, (fut, stem, text, number, files) in list(self._pending.items()):
            if token not in html:
                continue
            try:
                fig_html = H.figure(fut.result(), text, number, files)
            except Exception as exc:
                if self.strict:
                    raise
                msg = f"figure {stem!r} failed: {type(exc).__name__}: {exc}".splitlines()[0]
                self.warnings.append(msg)
                fig_html = H.error_box(f"Figure {number} could not be drawn", [msg])
            html = html.replace(token, fig_html)
            del self._pending[token]
        return html

    def figures_pending(self) -> int:
        return sum(1 for f, *_ in self._pending.values() if not f.done())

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
