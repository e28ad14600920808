"""ROBOBENCH_JIT: the element Functions compiled with the system C compiler, cached on disk."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from robobench.nlp import compile_nlp
from robobench.problems.registry import problem_definition


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
def test_jit_gives_the_same_numbers_and_caches(tmp_path, monkeypatch) -> None:
    d = problem_definition("block-1d:N=3")
    plain = compile_nlp(d)
    monkeypatch.setenv("ROBOBENCH_JIT", "1")
    monkeypatch.setenv("ROBOBENCH_JIT_DIR", str(tmp_path))
    jit = compile_nlp(d)
    libs = sorted(p.name for p in tmp_path.glob("*.so"))
    assert libs and all(n.startswith("element_") for n in libs)
    x = plain.x0 + 0.3
    lam = np.linspace(-1, 1, plain.m)
    assert np.array_equal(plain.grad_raw(x), jit.grad_raw(x))
    assert np.allclose(plain.hess_lag_raw(x, lam).toarray(), jit.hess_lag_raw(x, lam).toarray(),
                       rtol=1e-14, atol=1e-14)
    stamps = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.so")}
    compile_nlp(d)  # a second build reuses the libraries
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.so")} == stamps


def test_jit_off_by_default(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("ROBOBENCH_JIT", raising=False)
    monkeypatch.setenv("ROBOBENCH_JIT_DIR", str(tmp_path))
    compile_nlp(problem_definition("block-1d:N=3"))
    assert not list(tmp_path.glob("*.so"))
