"""Schema evolution of the store (robobench/bench/store.py ADDED_COLUMNS): fragments and packs
written before a column existed read back with nulls there, beside new rows that carry it."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
from test_report import row

from robobench.bench import store as S
from robobench.bench.store import Store

OLD_SCHEMA = pa.schema([f for f in S.RUNS_SCHEMA if f.name not in S.ADDED_COLUMNS])


def old_table(r: dict) -> pa.Table:
    full = {f.name: S._coerce(r.get(f.name), f.type) for f in OLD_SCHEMA}
    return pa.Table.from_pylist([full], schema=OLD_SCHEMA)


def test_old_fragment_and_old_pack_read_with_nulls(tmp_path: Path) -> None:
    st = Store(tmp_path)
    st.ensure_writable()
    old = row(seed=1, x=[1.0, 2.0])
    pq.write_table(old_table(old), st.runs_dir / f"{old['run_key']}.parquet")
    packed = row(seed=2)
    st.packs_dir.mkdir()
    pq.write_table(old_table(packed), st.packs_dir / "runs-old.parquet")
    new = row(seed=3, problem_metrics='{"gait": true}')
    st.write_run(new)
    df = st.runs().set_index("run_key")
    assert not st.problems and len(df) == 3
    assert df.loc[new["run_key"], "problem_metrics"] == '{"gait": true}'
    assert df.loc[[old["run_key"], packed["run_key"]], "problem_metrics"].isna().all()
    # the file-by-file path (one fragment; a pack) null-fills too
    assert st.read_run(old["run_key"])["problem_metrics"] is None
    assert st.read_run(old["run_key"])["x"] == [1.0, 2.0]
    assert st.read_run(packed["run_key"])["problem_metrics"] is None
    assert st.read_status([old["run_key"]]) == {old["run_key"]: ("converged", True)}
    # compaction carries the old rows into a pack of today's schema
    assert st.compact() == (3, 2)
    df2 = st.runs().set_index("run_key")
    assert df2.loc[new["run_key"], "problem_metrics"] == '{"gait": true}'
    assert df2["problem_metrics"].isna().sum() == 2


def test_a_missing_column_not_declared_added_is_still_an_error(tmp_path: Path) -> None:
    st = Store(tmp_path)
    st.ensure_writable()
    r = row(seed=4)
    t = old_table(r).drop_columns(["solver"])
    path = st.runs_dir / f"{r['run_key']}.parquet"
    pq.write_table(t, path)
    assert st._read(path, S.RUNS_SCHEMA) is None
    assert st.problems and "solver" in st.problems[0][1]
