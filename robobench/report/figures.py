"""Matplotlib figures of the report, drawn on the Agg canvas without pyplot.

Figures are built as ``matplotlib.figure.Figure`` objects with an explicit ``FigureCanvasAgg``:
no global pyplot state, no backend switch imposed on whoever imports robobench, nothing to
close. Each function takes a normalised runs frame (profiles.normalize_runs) and returns a
Figure, or None when it has nothing to draw; the caller (build.py) saves and captions it.
Colours come from one ``colors`` mapping so that a config has the same colour in every figure.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullLocator

#: figure width in inches; at DPI this fits the 1200 px column of the HTML page
WIDTH = 11.0
DPI = 110
#: smallest value drawn on a log axis (an exactly zero infeasibility would vanish otherwise)
LOG_FLOOR = 1e-16
UNSOLVED_COLOR = "#d62728"


def new_figure(width: float = WIDTH, height: float = 4.0) -> Figure:
    """A Figure with its own Agg canvas (savefig works without pyplot)."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def palette(configs: Sequence[str]) -> dict[str, str]:
    """A stable colour per config (tab10, then tab20 beyond ten configs)."""
    from matplotlib import colormaps

    names = list(dict.fromkeys(configs))
    cmap = colormaps["tab10" if len(names) <= 10 else "tab20"]
    n = cmap.N
    return {c: _hex(cmap(i % n)) for i, c in enumerate(names)}


def _hex(rgba: tuple[float, ...]) -> str:
    return "#" + "".join(f"{int(round(255 * v)):02x}" for v in rgba[:3])


def save_figure(fig: Figure, stem: Path, svg: bool = True) -> bytes:
    """Write ``stem.png`` and (unless ``svg`` is False) ``stem.svg``; return the PNG bytes
    (for embedding). The SVG is about a third of a figure's saving time.

    SVG metadata has no date, so an unchanged store gives byte-identical SVGs.
    """
    stem.parent.mkdir(parents=True, exist_ok=True)
    _restore_short_log_axes(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    data = buf.getvalue()
    stem.with_suffix(".png").write_bytes(data)
    if not svg:
        return data
    fig.set_layout_engine("none")  # keep the layout just computed: the SVG needs no second pass
    fig.savefig(stem.with_suffix(".svg"), format="svg", metadata={"Date": None})
    return data


def _positive_data(ax: object, which: str) -> bool | None:
    """Whether the artists already drawn on ``ax`` hold a finite positive value on axis
    ``which``; None when nothing is drawn yet (an empty axis can be made logarithmic)."""
    vals: list[np.ndarray] = []
    for line in ax.lines:  # type: ignore[attr-defined]
        vals.append(np.asarray(line.get_ydata() if which == "y" else line.get_xdata(), float))
    for coll in ax.collections:  # type: ignore[attr-defined]
        if coll.get_transform() != ax.transData:  # type: ignore[attr-defined]
            continue  # drawn in axes coordinates (e.g. strip_box's band of crosses)
        off = np.asarray(coll.get_offsets(), float).reshape(-1, 2)
        vals.append(off[:, 1] if which == "y" else off[:, 0])
    for patch in ax.patches:  # type: ignore[attr-defined]
        if hasattr(patch, "get_height"):
            vals.append(np.asarray([patch.get_y() + patch.get_height() if which == "y"
                                    else patch.get_x() + patch.get_width()], float))
    if not vals:
        return None
    v = np.concatenate([x.ravel() for x in vals]) if vals else np.array([])
    return bool(np.any(np.isfinite(v) & (v > 0)))


def render_pickled(blob: bytes, stem: str, svg: bool = True) -> bytes:
    """Save a pickled figure as ``stem``.png/.svg and return the PNG bytes: what a report's
    worker process runs, so that figures are drawn in parallel with the sections."""
    import pickle

    fig = pickle.loads(blob)
    FigureCanvasAgg(fig)
    return save_figure(fig, Path(stem), svg)


def _log(ax: object, which: str = "y") -> bool:
    """Make an axis logarithmic, with decade ticks only (minor tick labels cost half of a
    figure's drawing time and carry nothing the grid does not show); return True if it is.

    When the values drawn on it are all NaN, zero or negative (e.g. a group whose runs all
    timed out, a trace without that column) a log axis cannot be drawn (matplotlib raises
    "Data cannot be log-scaled"): the axis stays linear and says so in the panel.
    """
    if _positive_data(ax, which) is False:
        ax.text(0.5, 0.5, f"no positive {which} value to draw on a log axis",  # type: ignore
                transform=ax.transAxes, ha="center", va="center",  # type: ignore[attr-defined]
                fontsize=8, color="#777777")
        return False
    axis = ax.yaxis if which == "y" else ax.xaxis  # type: ignore[attr-defined]
    (ax.set_yscale if which == "y" else ax.set_xscale)("log")  # type: ignore[attr-defined]
    axis.set_minor_locator(NullLocator())
    return True


def _restore_short_log_axes(fig: Figure) -> None:
    """Give back minor ticks (and their labels) to log axes spanning under two decades,
    which would otherwise show one tick label or none."""
    from matplotlib.ticker import LogLocator

    for ax in fig.axes:
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "log" or not isinstance(axis.get_minor_locator(),
                                                           NullLocator):
                continue
            lo, hi = sorted(lim)
            if lo > 0 and math.log10(hi / lo) < 2.0:
                axis.set_minor_locator(LogLocator(subs="auto"))


def _grid(n: int, ncols: int, panel_h: float, width: float = WIDTH
          ) -> tuple[Figure, list]:
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    if n == 1:
        width = width * 0.62
    fig = new_figure(width, max(2.6, panel_h * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _short(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


# ---------------------------------------------------------------------------- Figs 3.3 / 3.4
def strip_box(runs: pd.DataFrame, metric: str = "n_grad", group_col: str = "config",
              panel_col: str = "problem", colors: Mapping[str, str] | None = None,
              order: Sequence[str] | None = None, ylabel: str = "gradient evaluations"
              ) -> Figure | None:
    """One panel per problem: solved runs as jittered points over a box plot, log y.

    Unsolved runs have no meaningful cost, so they are drawn as red crosses in a band above
    the panel (outside the log axis, so no tick suggests a value), with their count over each
    group; the legend gives the totals.
    This is the study's Figs 3.3/3.4 (gradient evaluations per solver from random starts).
    """
    if runs.empty:
        return None
    groups = list(order) if order is not None else sorted(runs[group_col].unique())
    colors = dict(colors or palette(groups))
    panels = sorted(runs[panel_col].unique())
    fig, axes = _grid(len(panels), 3 if len(panels) > 4 else len(panels), 3.3)
    rng = np.random.default_rng(0)
    n_ok = n_bad = 0
    for ax, panel in zip(axes, panels, strict=True):
        sub = runs[runs[panel_col] == panel]
        present = [g for g in groups if (sub[group_col] == g).any()]
        ok_vals = sub.loc[sub["solved"], metric].to_numpy(float)
        ok_vals = ok_vals[np.isfinite(ok_vals)]
        hi = max(float(np.nanmax(ok_vals)) if ok_vals.size else 10.0, 1.0)
        lo = max(min(float(np.nanmin(ok_vals)) if ok_vals.size else 1.0, hi), 1.0)
        band = ax.get_xaxis_transform()  # x in data, y in axes fraction: above the plot
        boxes, pos = [], []
        for i, g in enumerate(present):
            gs = sub[sub[group_col] == g]
            v = gs.loc[gs["solved"], metric].to_numpy(float)
            v = np.maximum(v[np.isfinite(v)], 1.0)
            bad = int((~gs["solved"]).sum())
            n_ok += v.size
            n_bad += bad
            if v.size:
                boxes.append(v)
                pos.append(i)
                ax.scatter(i + rng.uniform(-0.18, 0.18, v.size), v, s=14, alpha=0.7,
                           color=colors.get(g, "#555555"), edgecolors="none", zorder=3)
            if bad:
                ax.scatter(i + rng.uniform(-0.18, 0.18, bad), np.full(bad, 1.05), marker="x",
                           s=26, color=UNSOLVED_COLOR, zorder=4, clip_on=False,
                           transform=band)
                ax.annotate(f"{bad}", (i, 1.05), xytext=(0, 6), textcoords="offset points",
                            ha="center", fontsize=8, color=UNSOLVED_COLOR, xycoords=band)
        if boxes:
            ax.boxplot(boxes, positions=pos, widths=0.5, showfliers=False,
                       medianprops={"color": "black"}, boxprops={"color": "#444444"},
                       whiskerprops={"color": "#444444"}, capprops={"color": "#444444"})
        _log(ax)
        ax.set_ylim(lo / 2.0, hi * 2.0)
        ax.set_xticks(range(len(present)), [_short(g, 24) for g in present],
                      rotation=30 if len(present) > 3 else 0, ha="right" if len(present) > 3
                      else "center", fontsize=8)
        ax.set_xlim(-0.6, len(present) - 0.4)
        ax.set_title(_short(str(panel)), fontsize=9, pad=22)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(axis="y", which="major", alpha=0.3)
    handles = [Line2D([], [], marker="o", ls="", color="#555555", label=f"solved ({n_ok})"),
               Line2D([], [], marker="x", ls="", color=UNSOLVED_COLOR,
                      label=f"unsolved ({n_bad}), drawn above each panel with their count")]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    return fig


# ---------------------------------------------------------------------------- profiles
def profile_figure(curves: pd.DataFrame, x_col: str, y_col: str, xlabel: str, ylabel: str,
                   colors: Mapping[str, str], log2_x: bool, title: str = "",
                   counts: Mapping[str, str] | None = None) -> Figure | None:
    """Step curves of a performance (x = log2 tau) or data profile (x = budget, log axis).

    ``curves`` is profiles.step_profile output; its +inf row gives the level the curve keeps
    to the right edge (the fraction the config ever solves).
    """
    if curves.empty:
        return None
    fig = new_figure(WIDTH * 0.62, 4.2)
    ax = fig.subplots()
    fin = curves[np.isfinite(curves[x_col])]
    if log2_x:
        xs_all = np.log2(fin[x_col].to_numpy(float)) if len(fin) else np.array([0.0])
        x_lo, x_hi = 0.0, max(1.0, float(xs_all.max()) * 1.08 + 0.1)
    else:
        xs_all = fin[x_col].to_numpy(float) if len(fin) else np.array([1.0])
        x_lo = max(float(xs_all.min()) / 1.6, 0.5)
        x_hi = max(float(xs_all.max()) * 1.6, x_lo * 10)
    for cfg, g in curves.groupby("config", sort=False):
        g = g.sort_values(x_col)
        xf = g[np.isfinite(g[x_col])]
        xs = np.log2(xf[x_col].to_numpy(float)) if log2_x else xf[x_col].to_numpy(float)
        ys = xf[y_col].to_numpy(float)
        final = float(g[y_col].iloc[-1])
        px = np.concatenate([[x_lo], xs, [x_hi]])
        py = np.concatenate([[0.0], ys, [final]])
        label = f"{cfg} ({counts[cfg]})" if counts and cfg in counts else str(cfg)
        ax.plot(px, py, drawstyle="steps-post", lw=1.8, color=colors.get(str(cfg)),
                label=_short(label, 48))
    if not log2_x:
        _log(ax, "x")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    return fig


# ---------------------------------------------------------------------------- convergence
def pick_median_runs(runs: pd.DataFrame, group_cols: Sequence[str] = ("problem", "config")
                     ) -> pd.DataFrame:
    """The median run (by n_grad) of each group: among solved runs, else among all of them.

    Only runs with trace rows qualify. The lower median is taken so that the pick is an actual
    run; a group with no solved run gets its median unsolved run, marked by ``solved``.
    """
    have = runs[runs["trace_rows"].fillna(0) > 0]
    picks = []
    for _, g in have.groupby(list(group_cols), sort=True):
        pool = g[g["solved"]] if g["solved"].any() else g
        pool = pool.sort_values(["n_grad", "run_key"], na_position="last")
        picks.append(pool.iloc[(len(pool) - 1) // 2])
    return pd.DataFrame(picks) if picks else have.iloc[0:0]


def convergence_figure(picks: pd.DataFrame, traces: pd.DataFrame,
                       colors: Mapping[str, str], panel_col: str = "problem",
                       max_panels: int = 8) -> Figure | None:
    """inf_pr and inf_du against cumulative gradient evaluations, one row per problem.

    Both axes are logarithmic; a row logged before the first gradient evaluation is drawn at
    one evaluation, an exactly zero infeasibility at LOG_FLOOR. A dashed line is a run that
    was not solved (its group had no solved run). One legend for the whole figure.
    """
    if picks.empty or traces.empty:
        return None
    panels = sorted(picks[panel_col].unique())[:max_panels]
    fig = new_figure(WIDTH, max(3.0, 2.5 * len(panels) + 0.5))
    axes = fig.subplots(len(panels), 2, squeeze=False)
    by_key = {k: g.sort_values("row") for k, g in traces.groupby("run_key")}
    drawn = 0
    handles: dict[str, Line2D] = {}
    for row, panel in zip(axes, panels, strict=True):
        sub = picks[picks[panel_col] == panel]
        for _, run in sub.iterrows():
            tr = by_key.get(run["run_key"])
            if tr is None or tr.empty:
                continue
            drawn += 1
            ng = np.maximum.accumulate(
                np.nan_to_num(pd.to_numeric(tr["n_grad"], errors="coerce").to_numpy(float)))
            for ax, col in zip(row, ("inf_pr", "inf_du"), strict=True):
                y = pd.to_numeric(tr[col], errors="coerce").to_numpy(float)
                (line,) = ax.plot(np.maximum(ng, 1.0), np.maximum(np.abs(y), LOG_FLOOR),
                                  lw=1.4, color=colors.get(run["config"]),
                                  ls="-" if run["solved"] else "--")
                handles.setdefault(str(run["config"]), line)
        for ax, col in zip(row, ("primal infeasibility", "dual infeasibility"), strict=True):
            _log(ax)
            _log(ax, "x")
            ax.set_title(f"{_short(str(panel), 50)}: {col}", fontsize=9)
            ax.set_xlabel("cumulative gradient evaluations", fontsize=8)
            ax.grid(alpha=0.3)
    if handles:
        fig.legend([Line2D([], [], color=h.get_color()) for h in handles.values()],
                   [_short(k, 36) for k in handles], loc="outside lower center",
                   ncols=min(5, len(handles)), fontsize=8, frameon=False)
    return fig if drawn else None


# ---------------------------------------------------------------------------- warm starts
def metric_vs_disturbance(runs: pd.DataFrame, group_col: str, colors: Mapping[str, str],
                          metric: str = "n_grad", panel_col: str = "problem",
                          ylabel: str = "median gradient evaluations") -> Figure | None:
    """Median cost over solved runs against the disturbance d (log x), one line per group.

    d = 0 has no place on a log axis and is the reference the warm starts come from, so only
    d > 0 is drawn. A hollow marker is a d where some runs of the group were not solved.
    """
    df = runs[runs["disturbance"] > 0]
    if df.empty:
        return None
    panels = sorted(df[panel_col].unique())
    fig, axes = _grid(len(panels), 2, 3.4)
    for ax, panel in zip(axes, panels, strict=True):
        sub = df[df[panel_col] == panel]
        for grp, g in sub.groupby(group_col, sort=True):
            med = g[g["solved"]].groupby("disturbance")[metric].median().astype(float)
            med = med[np.isfinite(med)].sort_index()
            if med.empty:
                continue
            all_ok = g.groupby("disturbance")["solved"].all().reindex(med.index)
            color = colors.get(str(grp), None)
            ax.plot(med.index, med.to_numpy(), "-", lw=1.5, color=color,
                    label=_short(str(grp) or "(none)", 36))
            full, part = med[all_ok.to_numpy()], med[~all_ok.to_numpy()]
            ax.plot(full.index, full.to_numpy(), "o", ms=4, color=color)
            ax.plot(part.index, part.to_numpy(), "o", ms=5, mfc="white", color=color)
        _log(ax, "x")
        _log(ax)
        ax.set_xlabel("disturbance d", fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_title(_short(str(panel)), fontsize=9)
        ax.grid(alpha=0.3, which="both")
        if ax.lines:
            ax.legend(fontsize=7)
    return fig
