"""Optional JIT compilation of the element derivative Functions with the system C compiler.

Why: CasADi evaluates an SX Function in its virtual machine; compiled C code of the same
algorithm runs faster (measured in docs/collocation.md). Only the per-interval Functions of
``ProblemDef.elements`` are compiled (a few thousand operations each, seconds to compile),
never the whole problem.

Off by default: ``ROBOBENCH_JIT=1`` in the environment turns it on (``ROBOBENCH_JIT_DIR``
chooses the cache, default ``~/.cache/robobench/jit``). The C source CasADi generates for a
Function is hashed (SHA-256 of the text, the compiler and its flags); the shared library is
built once per hash with ``gcc -O2 -shared -fPIC`` (``$CC`` overrides gcc) and reused by every
later process, then loaded with ``casadi.external``. A failure to compile keeps the
interpreted Function (a warning says why): JIT changes speed, never results.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile
import warnings

import casadi as ca

FLAGS = ("-O2", "-shared", "-fPIC")


def enabled() -> bool:
    return os.environ.get("ROBOBENCH_JIT", "0") not in ("", "0", "false", "no")


def cache_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("ROBOBENCH_JIT_DIR",
                                       pathlib.Path.home() / ".cache" / "robobench" / "jit"))


def compiled(fun: ca.Function) -> ca.Function:
    """``fun`` compiled to a shared library (cached on disk by the hash of its C source), or
    ``fun`` itself when JIT is off or compiling fails."""
    if not enabled():
        return fun
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        warnings.warn(f"ROBOBENCH_JIT: no C compiler {cc!r}; evaluating interpreted",
                      stacklevel=2)
        return fun
    name = fun.name()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fun)
        src_path = pathlib.Path(cg.generate(tmp + os.sep))
        src = src_path.read_text()
        digest = hashlib.sha256("\n".join([src, cc, *FLAGS]).encode()).hexdigest()[:24]
        lib = cache_dir() / f"{name}_{digest}.so"
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            part = lib.with_suffix(f".{os.getpid()}.tmp")
            try:
                subprocess.run([cc, *FLAGS, str(src_path), "-o", str(part)], check=True,
                               capture_output=True, text=True, timeout=600)
                part.replace(lib)  # atomic: a parallel process sees all or nothing
            except (subprocess.SubprocessError, OSError) as exc:
                part.unlink(missing_ok=True)
                warnings.warn(f"ROBOBENCH_JIT: compiling {name} failed ({exc}); evaluating "
                              "interpreted", stacklevel=2)
                return fun
    return ca.external(name, str(lib))
