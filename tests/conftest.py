"""Test configuration: registers the fault-injection solvers (never available outside tests)."""

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).parent))

from faulty import FAULTY  # noqa: E402

from robobench.solvers import register_solver  # noqa: E402

for _name, _cls in FAULTY.items():
    register_solver(_name, f"faulty:{_cls}")
