"""The parquet result store: one atomic fragment per finished run.

Layout under the results directory::

    runs/<run_key>.parquet        one row: the run's meta, outcome, verification, counters, x, lam
    traces/<run_key>.parquet      the run's iteration rows (written before the run row)
    env/<hash>.json               environment captures (versions, machine, git commit)

A run counts as stored when its ``runs`` fragment exists and reads back. Fragments are written
to a temporary file in the same directory and renamed into place (``os.replace`` is atomic on
POSIX), so a killed driver or a concurrent one never leaves a half-written run that would be
mistaken for a finished one, and two writers of the same run_key leave exactly one row.
Every column has one fixed type (``RUNS_SCHEMA``), so fragments concatenate without coercion;
docs/results.md documents each column.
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
        if not self.runs_dir.is_dir():
            return set()
        return {p.stem for p in self.runs_dir.glob("*.parquet")}

    def _read(self, path: Path, schema: pa.Schema) -> pa.Table | None:
        """The columns of ``schema`` from one fragment, or None (reported) if it is unreadable."""
        try:
            return pq.read_table(path, columns=schema.names).cast(schema)
        except Exception as exc:  # corrupted, partial or foreign file: report and skip
            self.problems.append((str(path), f"{type(exc).__name__}: {exc}".splitlines()[0]))
            return None

    def read_run(self, key: str) -> dict[str, Any] | None:
        path = self.runs_dir / f"{key}.parquet"
        if not path.exists():
            return None
        table = self._read(path, RUNS_SCHEMA)
        return None if table is None or table.num_rows == 0 else table.to_pylist()[0]

    def read_status(self, keys: Iterable[str]) -> dict[str, tuple[str, bool]]:
        """(status, verified) of the given keys that are stored and read back; reads only
        their fragments (two columns each), so planning a study costs what the study is, not
        what the store holds."""
        out: dict[str, tuple[str, bool]] = {}
        present = self.stored_keys()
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
        import pandas as pd

        self.problems = []
        names = columns or [n for n in RUNS_SCHEMA.names
                            if heavy or n not in ("x", "lam_g", "lam_x", "x0")]
        schema = pa.schema([RUNS_SCHEMA.field(n) for n in names])
        tables = []
        if self.runs_dir.is_dir():
            fast = self._read_dataset(names)
            if fast is not None:
                return fast.cast(schema).to_pandas()
            for path in sorted(self.runs_dir.glob("*.parquet")):
                t = self._read(path, schema)
                if t is not None:
                    tables.append(t)
        if not tables:
            return pd.DataFrame({n: pd.Series(dtype=object) for n in names})
        return pa.concat_tables(tables).cast(schema).to_pandas()

    def _read_dataset(self, names: list[str]) -> pa.Table | None:
        """All run fragments in one multi-threaded pyarrow scan; None if any fragment fails to
        read, so that the caller falls back to reading file by file and reports the bad ones."""
        import pyarrow.dataset as ds

        try:
            return ds.dataset(self.runs_dir, format="parquet", schema=RUNS_SCHEMA
                              ).to_table(columns=names)
        except Exception:
            return None

    def traces(self, keys: Iterable[str] | None = None):
        import pandas as pd

        paths = (sorted(self.traces_dir.glob("*.parquet")) if keys is None
                 else [self.traces_dir / f"{k}.parquet" for k in keys])
        tables = [t for p in paths if p.exists() and (t := self._read(p, TRACES_SCHEMA))]
        if not tables:
            return pd.DataFrame({n: pd.Series(dtype=object) for n in TRACES_SCHEMA.names})
        return pa.concat_tables(tables).to_pandas()

    def environments(self) -> dict[str, dict[str, Any]]:
        out = {}
        for p in sorted((self.root / "env").glob("*.json")):
            try:
                out[p.stem] = json.loads(p.read_text())
            except (OSError, ValueError) as exc:
                self.problems.append((str(p), str(exc)))
        return out

    def delete(self, keys: Iterable[str]) -> None:
        for k in keys:
            (self.runs_dir / f"{k}.parquet").unlink(missing_ok=True)
            (self.traces_dir / f"{k}.parquet").unlink(missing_ok=True)
