#!/usr/bin/env bash
# One-shot setup on Debian: system Ipopt (for cyipopt) if missing and possible, then .venv
# with robobench and its dev tools. Without root or apt, cyipopt is skipped and the `ipopt`
# adapter reports itself unavailable; everything else (casadi-ipopt included) still works.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"

have_ipopt() { pkg-config --exists ipopt 2>/dev/null; }

if ! have_ipopt; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
    echo "setup: installing system Ipopt (coinor-libipopt-dev) for cyipopt"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq || echo "setup: apt-get update failed; trying the install anyway"
    apt-get install -y -qq coinor-libipopt-dev liblapack-dev libblas-dev pkg-config >/dev/null \
      || echo "setup: apt-get install failed; the ipopt adapter will be unavailable"
  else
    echo "setup: no root/apt: skipping system Ipopt; the ipopt adapter will be unavailable"
  fi
fi

# a C compiler for the optional JIT of the collocation's stage functions (ROBOBENCH_JIT=1,
# robobench/nlp_jit.py); without one, JIT requests fall back to interpreted evaluation
if ! command -v "${CC:-gcc}" >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
    echo "setup: installing gcc (for ROBOBENCH_JIT)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq gcc >/dev/null || echo "setup: gcc install failed; JIT unavailable"
  else
    echo "setup: no C compiler and no root/apt: ROBOBENCH_JIT will evaluate interpreted"
  fi
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install -q -e ".[dev]"
if have_ipopt; then
  .venv/bin/python -m pip install -q "cyipopt>=1.3" \
    || echo "setup: cyipopt failed to build; the ipopt adapter will be unavailable"
fi
.venv/bin/python -m pip install -q "dask>=2024.1" "distributed>=2024.1" \
  || echo "setup: dask not installed; the --dask backend will be unavailable"
echo "setup: done ($(.venv/bin/robobench --version))"
