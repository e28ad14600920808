"""The parquet result store: one atomic fragment per finished run.

Layout under the results directory::

    runs/<run_key>.parquet        one row: the run's meta, outcome, verification, counters, x, lam
    traces/<run_key>.parquet      the run's iteration rows (written before the run row)
    packs/runs-<id>.parquet       many run rows, merged by ``robobench compact``
    packs/traces-<id>.parquet     their trace rows
    env/<hash>.json               environment captures (versions, machine, git commit)

Thousands of one-row fragments cost a reader one file open each (the 4 917-run thesis store:
about 15 s per scan); :meth:`Store.compact` merges them into one pack per kind. A fragment always
wins over a pack row of the same key (it is newer: a rerun after compaction writes a fragment),
so compaction never has to be coordinated with writers. It writes the new packs first (atomic
rename) and only then removes what they replace, so an interrupted compaction leaves duplicates
that read back as one row, never a lost run.

A run counts as stored when its ``runs`` fragment exists and reads back. Fragments are written
to a temporary file in the same directory and renamed into place (``os.replace`` is atomic on
POSIX), so a killed driver or a concurrent one never leaves a half-written run that would be
mistaken for a finished one, and two writers of the same run_key leave exactly one row.
Every column has one fixed type (``RUNS_SCHEMA``), so fragments concatenate without coercion;
docs/results.md documents each column. A column added later (``ADDED_COLUMNS``) reads as null
from the fragments and packs written before it, so an old store needs no migration.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

LIST = pa.list_(pa.float64())

RUNS_SCHEMA = pa.schema([
    ("run_key", pa.string()), ("study", pa.string()), ("created", pa.string()),
    ("problem", pa.string()), ("problem_name", pa.string()), ("family", pa.string()),
    ("robot", pa.string()), ("formulation", pa.string()),
    ("n", pa.int64()), ("m", pa.int64()), ("n_eq", pa.int64()), ("n_comp", pa.int64()),
    ("solver", pa.string()), ("solver_options", pa.string()), ("start", pa.string()),
    ("seed", pa.int64()), ("disturbance", pa.float64()), ("warm_from", pa.string()),
    ("status", pa.string()), ("message", pa.string()), ("error_reason", pa.string()),
    ("verified", pa.bool_()), ("solved", pa.bool_()), ("verify_reason", pa.string()),
    ("inf_pr", pa.float64()), ("inf_pr_scaled", pa.float64()),
    ("stationarity", pa.float64()), ("stationarity_scaled", pa.float64()),
    ("stationarity_source", pa.string()), ("stationarity_returned", pa.float64()),
    ("complementarity", pa.float64()), ("complementarity_scaled", pa.float64()),
    ("mpcc_residual", pa.float64()), ("mpcc_stationarity", pa.string()),
    ("second_order", pa.string()),
    ("second_order_min_eig", pa.float64()), ("second_order_reason", pa.string()),
    ("f", pa.float64()), ("f_best", pa.float64()),
    ("obj_gap", pa.float64()), ("contact_mode", pa.string()),
    ("problem_metrics", pa.string()),
    ("iterations", pa.int64()), ("inner_iterations", pa.int64()),
    ("cg_iterations", pa.int64()),
    ("n_f", pa.int64()), ("n_grad", pa.int64()), ("n_g", pa.int64()), ("n_jac", pa.int64()),
    ("n_hess", pa.int64()), ("counting", pa.string()), ("eval_time", pa.float64()),
    ("solver_specific", pa.string()),
    ("wall_time", pa.float64()), ("cpu_time", pa.float64()), ("verify_time", pa.float64()),
    ("build_time", pa.float64()), ("harness_time", pa.float64()),
    ("solver_version", pa.string()), ("library_version", pa.string()),
    ("robobench_version", pa.string()), ("git_commit", pa.string()), ("host", pa.string()),
    ("threads", pa.string()), ("env_id", pa.string()), ("timeout", pa.float64()),
    ("x", LIST), ("lam_g", LIST), ("lam_x", LIST), ("x0", LIST), ("trace_rows", pa.int64()),
])

TRACES_SCHEMA = pa.schema([
    ("run_key", pa.string()), ("row", pa.int64()), ("iteration", pa.int64()),
    ("f", pa.float64()), ("inf_pr", pa.float64()), ("inf_du", pa.float64()),
    ("n_grad", pa.int64()), ("time", pa.float64()), ("mu", pa.float64()),
    ("outer", pa.int64()), ("extra", pa.string()),
])

#: columns added to RUNS_SCHEMA after stores were written without them: a fragment or pack
#: that lacks one reads back with nulls there (any other missing column is an error: a
#: foreign file). Add a column here, never only to the schema, when it joins an existing store.
ADDED_COLUMNS = frozenset({"problem_metrics"})

_STATUS_SCHEMA = pa.schema([RUNS_SCHEMA.field("status"), RUNS_SCHEMA.field("verified")])

_TRACE_FIXED = {"iteration", "f", "inf_pr", "inf_du", "n_grad", "time", "mu", "outer"}


def run_key(spec: dict[str, Any]) -> str:
    """Deterministic key of a run: a hash of its canonical JSON (sorted keys)."""
    blob = json.dumps(spec, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _write_atomic(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".parquet")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _fragments(d: Path) -> list[Path]:
    """The fragment files of a directory, sorted; hidden names (``.tmp-*`` of a write that was
    killed before its rename, ``_*``) are not fragments, as pyarrow.dataset also skips them."""
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob("*.parquet") if not p.name.startswith((".", "_")))


def _coerce(value: Any, typ: pa.DataType) -> Any:
    if value is None:
        return None
    if typ == LIST:
        arr = np.asarray(value, dtype=float).reshape(-1)
        return arr.tolist()
    if pa.types.is_floating(typ):
        try:
            return float(value)
        except (TypeError, ValueError):
            return None
    if pa.types.is_integer(typ):
        try:
            return int(value)
        except (TypeError, ValueError):
            return None
    if pa.types.is_boolean(typ):
        return bool(value)
    return str(value)


class Store:
    """A results directory. Reads skip (and report) fragments that do not read back."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.problems: list[tuple[str, str]] = []  # (file, reason) of unreadable fragments

    @property
    def runs_dir(self) -> Path:
        return self.root / "runs"

    @property
    def traces_dir(self) -> Path:
        return self.root / "traces"

    @property
    def packs_dir(self) -> Path:
        return self.root / "packs"

    def _packs(self, kind: str) -> list[Path]:
        return sorted(self.packs_dir.glob(f"{kind}-*.parquet")) if self.packs_dir.is_dir() else []

    def _pack_table(self, kind: str, columns: list[str],
                    keys: set[str] | None = None) -> pa.Table | None:
        """Rows of the ``kind`` packs (optionally only ``keys``), or None when there is none."""
        import pyarrow.compute as pc

        schema = RUNS_SCHEMA if kind == "runs" else TRACES_SCHEMA
        sub = pa.schema([schema.field(n) for n in columns])
        tables = [t for p in self._packs(kind) if (t := self._read(p, sub)) is not None]
        if not tables:
            return None
        t = pa.concat_tables(tables)
        if keys is not None:
            t = t.filter(pc.is_in(t["run_key"], value_set=pa.array(sorted(keys), pa.string())))
        return t

    def fragment_count(self) -> int:
        """How many one-run fragment files the store holds (``robobench compact`` merges them)."""
        return len(_fragments(self.runs_dir))

    def ensure_writable(self) -> None:
        """Create the directories, or raise OSError with a clear message."""
        for d in (self.runs_dir, self.traces_dir, self.root / "env"):
            d.mkdir(parents=True, exist_ok=True)
            if not os.access(d, os.W_OK):
                raise PermissionError(f"results directory {d} is not writable")

    # ------------------------------------------------------------------ writing
    def write_run(self, row: dict[str, Any], trace: Iterable[dict[str, Any]] = ()) -> None:
        """Store one finished run: its trace fragment first, then its run fragment."""
        key = row["run_key"]
        trace = list(trace)
        cols: dict[str, list[Any]] = {f.name: [] for f in TRACES_SCHEMA}
        for i, t in enumerate(trace):
            cols["run_key"].append(key)
            cols["row"].append(i)
            for name in _TRACE_FIXED:
                cols[name].append(_coerce(t.get(name), TRACES_SCHEMA.field(name).type))
            extra = {k: v for k, v in t.items() if k not in _TRACE_FIXED}
            cols["extra"].append(json.dumps(extra, default=float) if extra else "")
        _write_atomic(pa.table(cols, schema=TRACES_SCHEMA), self.traces_dir / f"{key}.parquet")
        full = {f.name: _coerce(row.get(f.name), f.type) for f in RUNS_SCHEMA}
        full["trace_rows"] = len(trace)
        table = pa.Table.from_pylist([full], schema=RUNS_SCHEMA)
        _write_atomic(table, self.runs_dir / f"{key}.parquet")

    def write_environment(self, env: dict[str, Any]) -> str:
        blob = json.dumps(env, sort_keys=True, default=str)
        env_id = hashlib.sha256(blob.encode()).hexdigest()[:12]
        path = self.root / "env" / f"{env_id}.json"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(env, indent=2, sort_keys=True, default=str))
            os.replace(tmp, path)
        return env_id

    # ------------------------------------------------------------------ reading
    def stored_keys(self) -> set[str]:
        keys = {p.stem for p in _fragments(self.runs_dir)}
        packed = self._pack_table("runs", ["run_key"])
        if packed is not None:
            keys |= set(packed["run_key"].to_pylist())
        return keys

    def _read(self, path: Path, schema: pa.Schema) -> pa.Table | None:
        """The columns of ``schema`` from one fragment, or None (reported) if it is unreadable.

        A fragment written before a column of ADDED_COLUMNS existed reads with nulls there."""
        try:
            pf = pq.ParquetFile(path)  # one open: the footer gives the columns, then the read
            have = set(pf.schema_arrow.names)
            lacking = [n for n in schema.names if n not in have and n in ADDED_COLUMNS]
            table = pf.read(columns=[n for n in schema.names if n not in lacking])
            for n in lacking:
                table = table.append_column(schema.field(n), pa.nulls(table.num_rows,
                                                                      schema.field(n).type))
            return table.select(schema.names).cast(schema)
        except Exception as exc:  # corrupted, partial or foreign file: report and skip
            self.problems.append((str(path), f"{type(exc).__name__}: {exc}".splitlines()[0]))
            return None

    def read_run(self, key: str) -> dict[str, Any] | None:
        path = self.runs_dir / f"{key}.parquet"
        if path.exists():
            table = self._read(path, RUNS_SCHEMA)
        else:
            table = self._pack_table("runs", RUNS_SCHEMA.names, {key})
        return None if table is None or table.num_rows == 0 else table.to_pylist()[-1]

    def read_status(self, keys: Iterable[str]) -> dict[str, tuple[str, bool]]:
        """(status, verified) of the given keys that are stored and read back; reads only
        their fragments (two columns each), so planning a study costs what the study is, not
        what the store holds."""
        out: dict[str, tuple[str, bool]] = {}
        present = {p.stem for p in _fragments(self.runs_dir)}
        keys = list(keys)
        packed = self._pack_table("runs", ["run_key", *_STATUS_SCHEMA.names],
                                  {k for k in keys if k not in present})
        if packed is not None:
            for t in packed.to_pylist():
                out[t["run_key"]] = (str(t["status"]), bool(t["verified"]))
        for k in keys:
            if k not in present:
                continue
            table = self._read(self.runs_dir / f"{k}.parquet", _STATUS_SCHEMA)
            if table is not None and table.num_rows:  # unreadable: not a stored run
                t = table.to_pylist()[0]
                out[k] = (str(t["status"]), bool(t["verified"]))
        return out

    def runs(self, columns: list[str] | None = None, heavy: bool = False):
        """All runs as a pandas DataFrame; list columns (x, lam) only with ``heavy=True``."""
        return self.runs_table(columns, heavy).to_pandas()

    def runs_table(self, columns: list[str] | None = None, heavy: bool = False,
                   keys: set[str] | None = None) -> pa.Table:
        """All runs (or those of ``keys``) as one arrow table: the packs' rows, replaced by the
        fragments of the same key; fragments that do not read back are reported in
        ``problems`` and left out."""
        self.problems = []
        names = list(columns or [n for n in RUNS_SCHEMA.names
                                 if heavy or n not in ("x", "lam_g", "lam_x", "x0")])
        if "run_key" not in names:
            names = ["run_key", *names]
        schema = pa.schema([RUNS_SCHEMA.field(n) for n in names])
        frag = None
        if self.runs_dir.is_dir():
            paths = (_fragments(self.runs_dir) if keys is None else
                     [p for k in sorted(keys) if (p := self.runs_dir / f"{k}.parquet").exists()])
            frag = self._read_fragments(paths, names, schema) if paths else None
        packed = self._pack_table("runs", names, keys)
        if packed is not None and frag is not None and frag.num_rows:
            import pyarrow.compute as pc

            packed = packed.filter(pc.invert(pc.is_in(packed["run_key"],
                                                      value_set=frag["run_key"])))
        tables = [t.cast(schema) for t in (packed, frag) if t is not None]
        if not tables:
            return schema.empty_table()
        out = pa.concat_tables(tables)
        if columns is not None and "run_key" not in columns:
            out = out.drop_columns(["run_key"])
        return out

    def _read_fragments(self, paths: list[Path], names: list[str], schema: pa.Schema
                        ) -> pa.Table | None:
        """The given run fragments in one multi-threaded scan, or file by file (reporting the
        unreadable ones) when the scan fails."""
        fast = self._read_dataset(names, paths)
        if fast is not None:
            return fast.cast(schema)
        tables = [t for p in paths if (t := self._read(p, schema)) is not None]
        return pa.concat_tables(tables) if tables else None

    def _read_dataset(self, names: list[str], paths: list[Path] | None = None,
                      schema: pa.Schema = RUNS_SCHEMA) -> pa.Table | None:
        """Fragments in one multi-threaded pyarrow scan; None if any fragment fails to read,
        so that the caller falls back to reading file by file and reports the bad ones."""
        import pyarrow.dataset as ds

        try:
            src = [str(p) for p in paths] if paths is not None else self.runs_dir
            return ds.dataset(src, format="parquet", schema=schema).to_table(columns=names)
        except Exception:
            return None

    def traces(self, keys: Iterable[str] | None = None):
        """Trace rows of the given runs (all when None) as a DataFrame (:meth:`traces_table`)."""
        import pandas as pd

        t = self.traces_table(keys)
        if t is None:
            return pd.DataFrame({n: pd.Series(dtype=object) for n in TRACES_SCHEMA.names})
        return t.to_pandas()

    def traces_table(self, keys: Iterable[str] | None = None) -> pa.Table | None:
        """Trace rows of the given runs (all when None): a run's trace fragment if it has one,
        else its rows in the packs; None when there is none."""
        if keys is None:
            paths = _fragments(self.traces_dir)
        else:
            keys = set(keys)
            paths = [p for k in sorted(keys) if (p := self.traces_dir / f"{k}.parquet").exists()]
        frag = None
        if paths:
            frag = self._read_dataset(TRACES_SCHEMA.names, paths, TRACES_SCHEMA)
            if frag is None:
                tables = [t for p in paths if (t := self._read(p, TRACES_SCHEMA))]
                frag = pa.concat_tables(tables) if tables else None
        have = {p.stem for p in paths}
        rest = None if keys is None else {k for k in keys if k not in have}
        packed = None if rest is not None and not rest else self._pack_table(
            "traces", TRACES_SCHEMA.names, rest)
        if packed is not None and keys is None and have:
            import pyarrow.compute as pc

            packed = packed.filter(pc.invert(pc.is_in(
                packed["run_key"], value_set=pa.array(sorted(have), pa.string()))))
        tables = [t.cast(TRACES_SCHEMA) for t in (packed, frag) if t is not None]
        return pa.concat_tables(tables) if tables else None

    def environments(self) -> dict[str, dict[str, Any]]:
        out = {}
        for p in sorted((self.root / "env").glob("*.json")):
            try:
                out[p.stem] = json.loads(p.read_text())
            except (OSError, ValueError) as exc:
                self.problems.append((str(p), str(exc)))
        return out

    def delete(self, keys: Iterable[str]) -> None:
        """Remove runs: their fragments, and their rows from the packs (rewritten)."""
        import pyarrow.compute as pc

        keys = set(keys)
        for k in keys:
            (self.runs_dir / f"{k}.parquet").unlink(missing_ok=True)
            (self.traces_dir / f"{k}.parquet").unlink(missing_ok=True)
        drop = pa.array(sorted(keys), pa.string())
        for kind, schema in (("traces", TRACES_SCHEMA), ("runs", RUNS_SCHEMA)):
            for p in self._packs(kind):
                t = self._read(p, schema)
                if t is None:
                    continue
                mask = pc.is_in(t["run_key"], value_set=drop)
                if pc.any(mask).as_py():
                    _write_atomic(t.filter(pc.invert(mask)), p)

    def compact(self) -> tuple[int, int]:
        """Merge every readable fragment and pack into one pack per kind; return (runs in the
        new pack, fragments removed). Unreadable fragments stay where they are (reported).

        Safe against an interruption and against readers: the new packs are complete on disk
        (written to a temporary file, renamed) before anything they replace is removed, and a
        leftover fragment reads as the same run as its pack row.
        """
        import time

        self.problems = []
        run_paths = _fragments(self.runs_dir)
        runs = self.runs_table(heavy=True)
        unreadable = {Path(f) for f, _ in self.problems}
        keys = set(runs["run_key"].to_pylist())
        old_packs = self._packs("runs") + self._packs("traces")
        trace_paths = [p for p in _fragments(self.traces_dir) if p.stem in keys]
        traces = self.traces_table(keys)
        stamp = f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"
        self.packs_dir.mkdir(parents=True, exist_ok=True)
        tr_table = traces if traces is not None else TRACES_SCHEMA.empty_table()
        new_tr = self.packs_dir / f"traces-{stamp}.parquet"
        new_runs = self.packs_dir / f"runs-{stamp}.parquet"
        _write_atomic(tr_table, new_tr)
        _write_atomic(runs.cast(RUNS_SCHEMA), new_runs)
        removed = 0
        for p in run_paths:
            if p not in unreadable and p.stem in keys:
                p.unlink(missing_ok=True)
                removed += 1
        for p in trace_paths:
            p.unlink(missing_ok=True)
        for p in old_packs:
            if p not in (new_tr, new_runs):
                p.unlink(missing_ok=True)
        return runs.num_rows, removed
