"""Problem construction in the driver, under the runs' own limits.

The driver builds each (problem, formulation) once so that forked workers inherit the compiled
CasADi functions (bench/executor.py). A build is part of what a run costs: a collocation
problem of N = 2 000 takes half a minute to differentiate, so a ``--timeout 5`` that started
counting only after the build would be no limit. Each build therefore runs under

- the largest wall-clock limit among the runs on it, by SIGALRM, repeated until it gets through
  (Python code is interrupted between CasADi calls; one call, e.g. one ``hessian``, finishes
  first: seconds at most on the problems measured), and
- the memory cap, by lowering the driver's RLIMIT_AS soft limit to the runs' cap for the
  duration of the build (and restoring it), so ``--memory`` means the same in construction as
  in the solve.

Construction has two parts, both under these limits: the definition (the builder's symbolic
expressions), which planning needs first because every run key hashes it
(:func:`define_within_limit`; a problem that cannot be defined in time has no digest, so its
runs are stored as failed rows under a marker digest, ``undefined``, and not run), and the
compilation (:func:`build_one`; a failure becomes a failed row for each of its runs). The
duration of both is charged to each run on the problem.
"""

from __future__ import annotations

import resource
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from robobench.bench.spec import transcription
from robobench.errors import BadInput
from robobench.problems import build_problem
from robobench.problems.registry import problem_digest

#: seconds between repeated alarms once a build is over its limit
ALARM_REPEAT = 0.05


class ConstructionTimeout(BaseException):
    """Raised (by SIGALRM) in the driver when a build exceeds its wall-clock limit.

    A BaseException, like KeyboardInterrupt, and raised again every ALARM_REPEAT seconds until
    it gets through: CasADi's Python wrappers catch exceptions (a bare ``except:`` in
    DM_from_array, called for every numpy operand), and a timeout they swallowed let a 5 s
    limit become a 108 s build."""


@dataclass
class Built:
    seconds: float
    #: the problem's metadata for the rows (only the family when the build failed)
    meta: dict[str, Any] | None = None
    #: (status, reason) when the build failed
    failure: tuple[str, str] | None = None


@contextmanager
def construction_limits(seconds: float, memory_mb: int) -> Iterator[None]:
    """Wall-clock (SIGALRM, main thread only) and address-space limits for the block.

    Once the alarm has fired, any exception leaving the block is a ConstructionTimeout: the
    timeout raised inside CasADi's wrappers or during traceback formatting can surface as
    another exception (seen once under load), and that is still a time limit, not a failed
    build."""
    use_alarm = threading.current_thread() is threading.main_thread() and seconds > 0
    old_handler = None
    armed = [True]
    fired = [False]
    if use_alarm:
        def on_alarm(signum: int, frame: Any) -> None:
            if armed[0]:
                fired[0] = True
                raise ConstructionTimeout(f"problem construction exceeded the wall-clock "
                                          f"limit of {seconds:g} s")

        old_handler = signal.signal(signal.SIGALRM, on_alarm)
        # a timeout raised inside a finalizer (a CasADi object's __del__ during the build)
        # cannot propagate and goes to sys.unraisablehook; the repeating alarm raises it
        # again where it can, so it is dropped here rather than handed on: the next alarm
        # could interrupt the hook it was handed to (pytest's failed a test that way)
        old_hook = sys.unraisablehook

        def quiet_timeouts(unraisable: Any) -> None:
            if not isinstance(unraisable.exc_value, ConstructionTimeout):
                old_hook(unraisable)

        sys.unraisablehook = quiet_timeouts
        # the alarm repeats until the timeout gets through: CasADi's wrappers have bare
        # `except:` clauses (DM_from_array) that swallow one raised inside them
        signal.setitimer(signal.ITIMER_REAL, seconds, ALARM_REPEAT)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    lowered = False
    if memory_mb > 0:
        cap = memory_mb * 1024 * 1024
        if hard != resource.RLIM_INFINITY:
            cap = min(cap, hard)
        try:
            resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
            lowered = True
        except (ValueError, OSError):
            pass
    try:
        yield
    except Exception as exc:
        if fired[0]:
            raise ConstructionTimeout(f"problem construction exceeded the wall-clock limit of "
                                      f"{seconds:g} s ({type(exc).__name__} as it was "
                                      f"interrupted)") from exc
        raise
    finally:
        armed[0] = False
        if lowered:
            resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old_handler)
            sys.unraisablehook = old_hook


#: seconds each problem id's definition took (built by plan() for its run keys, under the limit)
DEFINITION_SECONDS: dict[str, float] = {}


def define_within_limit(problem: str, seconds: float, memory_mb: int = 0
                        ) -> tuple[str, str] | None:
    """Build the problem's definition (and its digest, part of every run key) under the
    wall-clock limit and the memory cap: None when it fits, else (status, why not). Planning
    needs the run keys before any run starts, so this is the first construction a study does."""
    t0 = time.perf_counter()
    try:
        with construction_limits(seconds, memory_mb):
            problem_digest(problem)
    except ConstructionTimeout as exc:
        return "time_limit", f"{exc} while building its definition (the run key needs it)"
    except MemoryError:
        return "error", (f"MemoryError: problem construction exceeded the memory cap "
                         f"({memory_mb} MB) while building its definition (the run key needs it)")
    except Exception:  # noqa: BLE001 - bad ids and broken builders are reported where they were
        return None
    DEFINITION_SECONDS[problem] = time.perf_counter() - t0
    return None


def problem_family(problem: str) -> dict[str, Any]:
    """What is known of a problem that could not be built: its registry family."""
    from robobench.problems import parse_problem_id

    return {"family": parse_problem_id(problem)[0].family}


def build_one(problem: str, formulation: str, seconds: float, memory_mb: int) -> Built:
    from robobench.bench.worker import meta_fields

    # the definition, built while planning, is part of the construction and of its limit
    t0 = time.perf_counter() - DEFINITION_SECONDS.get(problem, 0.0)
    try:
        with construction_limits(max(1e-3, seconds - (time.perf_counter() - t0)), memory_mb):
            nlp = build_problem(problem, transcription(formulation))
    except ConstructionTimeout:
        return Built(time.perf_counter() - t0, problem_family(problem), (
            "time_limit", f"problem construction exceeded the wall-clock limit of {seconds:g} s"
            f" ({DEFINITION_SECONDS.get(problem, 0.0):.3g} s of it building the definition)"))
    except MemoryError:
        return Built(time.perf_counter() - t0, problem_family(problem), (
            "error", f"MemoryError: problem construction exceeded the memory cap "
            f"({memory_mb} MB)"))
    except BadInput:
        raise
    except Exception as exc:  # a problem that cannot be built costs its runs, not the study
        return Built(time.perf_counter() - t0, problem_family(problem), (
            "error", f"problem construction failed: {type(exc).__name__}: {exc}"[:2000]))
    return Built(time.perf_counter() - t0, meta_fields(nlp))


def build_all(limits: dict[tuple[str, str], float], memory_mb: int
              ) -> dict[tuple[str, str], Built]:
    """Build each (problem, formulation) under its wall-clock limit and the memory cap."""
    return {key: build_one(*key, limits[key], memory_mb) for key in sorted(limits)}
