"""`robobench compact`: fragments merged into packs read back as the same store; a fragment
written after compaction wins; delete reaches packed rows; unreadable fragments stay put."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from click.testing import CliRunner
from test_report import row, trace

from robobench.bench.store import Store
from robobench.cli import main


def filled(root: Path, n: int = 6) -> Store:
    st = Store(root)
    for seed in range(n):
        st.write_run(row(seed=seed, n_grad=10 + seed, f=1.0 + seed, x=[seed, 2.0]),
                     trace((5, 1, 1), (1, 0, 10 + seed)))
    return st


def frame(st: Store) -> pd.DataFrame:
    return st.runs(heavy=True).sort_values("run_key").reset_index(drop=True)


def test_compacted_store_reads_back_the_same(tmp_path: Path):
    st = filled(tmp_path / "res")
    before, tr_before = frame(st), st.traces().sort_values(["run_key", "row"])
    keys = st.stored_keys()
    status = st.read_status(keys)
    n, removed = st.compact()
    assert (n, removed) == (6, 6)
    assert st.fragment_count() == 0 and not list(st.traces_dir.glob("*.parquet"))
    assert len(list(st.packs_dir.glob("*.parquet"))) == 2
    pd.testing.assert_frame_equal(frame(st), before)
    pd.testing.assert_frame_equal(st.traces().sort_values(["run_key", "row"])
                                  .reset_index(drop=True), tr_before.reset_index(drop=True))
    assert st.stored_keys() == keys and st.read_status(keys) == status
    k = sorted(keys)[2]
    assert st.read_run(k)["n_grad"] == before.set_index("run_key").loc[k, "n_grad"]
    assert len(st.traces([k])) == 2
    # compacting again merges the old pack into a new one
    assert st.compact() == (6, 0) and len(list(st.packs_dir.glob("*.parquet"))) == 2


def test_fragment_after_compaction_wins_and_delete_reaches_packs(tmp_path: Path):
    st = filled(tmp_path / "res")
    st.compact()
    k = sorted(st.stored_keys())[0]
    old = st.read_run(k)
    new = {**old, "n_grad": 999, "x": [7.0, 7.0]}
    st.write_run(new, trace((3, 1, 1), (2, 0, 5), (1, 0, 999)))
    runs = st.runs()
    assert len(runs) == 6 and runs.set_index("run_key").loc[k, "n_grad"] == 999
    assert st.read_run(k)["n_grad"] == 999 and len(st.traces([k])) == 3
    assert len(st.traces()) == 5 * 2 + 3
    st.delete([k])
    assert k not in st.stored_keys() and len(st.runs()) == 5 and st.traces([k]).empty
    other = sorted(st.stored_keys())[0]
    st.delete([other])  # a packed-only run
    assert len(st.runs()) == 4 and st.read_run(other) is None


def test_compact_command_leaves_unreadable_fragments(tmp_path: Path):
    st = filled(tmp_path / "res")
    (st.runs_dir / "truncated.parquet").write_bytes(b"PAR1 not really")
    res = CliRunner().invoke(main, ["compact", str(tmp_path / "res")])
    assert res.exit_code == 0, res.output
    assert "6 run(s) packed, 6 fragment(s) merged" in res.output
    assert "truncated.parquet" in res.output
    assert [p.name for p in st.runs_dir.glob("*.parquet")] == ["truncated.parquet"]
    assert len(st.runs()) == 6 and len(st.problems) == 1
    bad = CliRunner().invoke(main, ["compact", str(tmp_path / "nothing")])
    assert bad.exit_code == 2 and "no results store" in bad.output


def test_hidden_temporary_files_are_not_fragments(tmp_path: Path):
    """A write killed before its rename leaves `.tmp-*.parquet`: not a run, not a problem."""
    st = filled(tmp_path / "res", 2)
    (st.runs_dir / ".tmp-abc.parquet").write_bytes(b"half a file")
    (st.traces_dir / ".tmp-def.parquet").write_bytes(b"half a file")
    assert len(st.runs()) == 2 and not st.problems
    assert ".tmp-abc" not in st.stored_keys() and st.fragment_count() == 2
    assert len(st.traces()) == 4 and not st.problems
