"""Test configuration: loads the fault-injection solvers (tests/faulty.py) as a plugin file."""

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).parent))

from robobench.plugins import load_file  # noqa: E402

FAULTY_PLUGIN = str(Path(__file__).with_name("faulty.py"))
load_file(FAULTY_PLUGIN)


@pytest.fixture
def sections_snapshot():
    """The report's section registry restored after a test that registers sections."""
    from robobench.report import registry as R

    saved = dict(R._SECTIONS)
    yield
    R._SECTIONS.clear()
    R._SECTIONS.update(saved)
