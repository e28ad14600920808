"""Studies that survive their driver: kill -9 and resume, two drivers on one store, Dask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import FAULTY_PLUGIN

from robobench.bench.store import Store

ROBOBENCH = Path(sys.executable).with_name("robobench")
pytestmark = pytest.mark.skipif(not ROBOBENCH.exists(), reason="console script not installed")

SUITE = """
description = "resume test"
timeout = 30
[[group]]
problems = ["rosenbrock-box", "mpcc-toy"]
solvers = ["test-good", "test-raise"]
start = "random"
seeds = {seeds}
"""


def env() -> dict[str, str]:
    return dict(os.environ)


def suite(tmp_path: Path, seeds: int) -> str:
    """The resume suite, loading the fault-injection solvers through its ``plugins`` key."""
    p = tmp_path / "resume.toml"
    p.write_text(f"plugins = [{FAULTY_PLUGIN!r}]\n" + SUITE.format(seeds=seeds))
    return str(p)


def test_kill_9_then_resume_keeps_every_finished_run_once(tmp_path):
    path, out = suite(tmp_path, 15), tmp_path / "results"
    cmd = [str(ROBOBENCH), "suite", path, "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    runs = out / "runs"
    while time.time() < deadline:
        # stored runs only: pathlib's "*" also matches a hidden .tmp-* file being written
        if runs.is_dir() and len(list(runs.glob("[!.]*.parquet"))) >= 5:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # a fragment the kill caught mid-write is a hidden temporary file, never a stored run
    before = {p.name: p.stat().st_mtime_ns for p in runs.glob("[!.]*.parquet")}
    assert 5 <= len(before) < 60
    done = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{len(before)} run(s) already stored" in done.stderr
    store = Store(out)
    df = store.runs()
    assert len(df) == 60 and df["run_key"].is_unique and not store.problems
    for name, mtime in before.items():  # finished runs were not redone
        assert (runs / name).stat().st_mtime_ns == mtime


def test_two_concurrent_drivers_on_one_store(tmp_path):
    path, out = suite(tmp_path, 8), tmp_path / "results"
    cmd = [str(ROBOBENCH), "suite", path, "--out", str(out)]
    procs = [subprocess.Popen(cmd, env=env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE) for _ in range(2)]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read()
    df = Store(out).runs()
    assert len(df) == 32 and df["run_key"].is_unique
    good = df[(df.solver == "test-good") & (df.problem == "rosenbrock-box")]
    assert len(good) == 8 and good["solved"].all()


def test_rerun_failed_reruns_only_failures(tmp_path):
    path, out = suite(tmp_path, 2), tmp_path / "results"
    base = [str(ROBOBENCH), "suite", path, "--out", str(out)]
    subprocess.run(base, env=env(), check=True, capture_output=True, timeout=120)
    again = subprocess.run(base + ["--rerun-failed"], env=env(), capture_output=True, text=True,
                           timeout=120)
    assert again.returncode == 0
    # only test-good on rosenbrock-box verifies (2 runs); the 6 failed or unverified rerun
    assert "2 run(s) already stored" in again.stderr
    assert "suite resume: 6 run(s)" in again.stdout


def test_dask_local_cluster_gives_the_same_rows_as_processes(tmp_path):
    pytest.importorskip("distributed")
    path = suite(tmp_path, 2)
    cols = ["run_key", "status", "n_grad", "n_f", "iterations", "f"]
    frames = []
    for flag in (["-j", "2"], ["--dask", "local:2"]):
        out = tmp_path / flag[-1].replace(":", "_")
        r = subprocess.run([str(ROBOBENCH), "suite", path, "--out", str(out), *flag], env=env(),
                           capture_output=True, text=True, timeout=180)
        assert r.returncode == 0, r.stderr
        frames.append(Store(out).runs()[cols].sort_values("run_key").reset_index(drop=True))
    assert frames[0].equals(frames[1])
