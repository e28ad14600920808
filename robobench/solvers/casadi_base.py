"""The shared driver of the CasADi ``nlpsol`` adapters (casadi_solvers: ipopt, sqpmethod, uno,
alpaqa; casadi_fatrop: fatrop).

Each plugin gets the problem symbolically (``nlp.sym_x, sym_p, sym_f, sym_g``) and differentiates
it itself, so the NLP's counters never see its evaluations. Counts come from the plugin's own
``stats()`` (``Result.counting = "plugin-stats"``), mapped onto ``n_f, n_grad, n_g, n_jac, n_hess``
as documented per adapter below and in docs/solvers.md; the raw ``n_call_*`` numbers are kept in
``solver_specific["plugin_stats"]`` so any other mapping can be recomputed.

Why the solver object is built outside the timed region and cached: constructing an nlpsol
differentiates the problem (seconds for a robot model) and is set-up, not the solver's work
(benchopt's rule: time only ``run``). ``Result.wall_time`` is the solver call alone. The cache
key holds the problem's symbolic objective itself (not its id) and the plugin options, so a
disturbed copy of the same NLP (same symbols, other ``p``) reuses the compiled solver.

Multipliers: CasADi's sign convention is robobench's (``L = f + lam_g' g + lam_x' x``), so results
are passed through; the tests check stationarity on hs071 and on rosenbrock-box.

Traces: ipopt reports obj/inf_pr/inf_du/mu per iteration in ``stats()["iterations"]``; sqpmethod
and uno call an ``iteration_callback`` with the iterate, from which f, inf_pr and inf_du are
computed after the timed solve with the uncounted evaluators. alpaqa and fatrop call no
callback: their traces are empty. ``n_grad`` per trace row is unknown for plugins (NaN).
The same callback enforces ``max_time`` for plugins that have no wall-clock limit of their own.
"""

from __future__ import annotations

import contextlib
import glob
import io
import math
import os
import sys
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from robobench.kkt import stationarity
from robobench.nlp import NLP
from robobench.solvers.base import Result, Solver, Status
from robobench.solvers.ipopt import (
    resolve_warm,
)

WARM_PRIMAL_CHOICES = ("auto", "none", "primal")
WARM_PRIMAL_DOC = ("warm start: 'none' or 'primal' (the plugin ignores given multipliers, so "
                   "'auto' never means primal-dual here)")

#: how many compiled plugin solvers a process keeps (each holds its derivative functions)
CACHE_SIZE = 8


def _casadi() -> Any:
    import casadi  # heavy import: on use

    return casadi


def _casadi_dir() -> str:
    return os.path.dirname(_casadi().__file__)


def _lib_version(stem: str) -> str:
    """Version from a bundled shared library's file name, e.g. libfatrop.so.1.1.8 -> 1.1.8."""
    best = ""
    for path in glob.glob(os.path.join(_casadi_dir(), f"lib{stem}.so.*")):
        ver = path.rsplit(".so.", 1)[1]
        if ver.count(".") > best.count("."):
            best = ver
    return best


@contextlib.contextmanager
def _quiet(enabled: bool) -> Iterator[None]:
    """Silence a plugin: CasADi's own prints go through Python's sys.stdout, but bundled C/C++
    libraries (qpOASES' banner, for instance) write to file descriptor 1 directly."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (a detached worker): nothing to silence at fd level
        with contextlib.redirect_stdout(io.StringIO()):
            yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            with contextlib.redirect_stdout(io.StringIO()):
                yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _make_recorder_class() -> type:
    ca = _casadi()

    class _Recorder(ca.Callback):
        """An nlpsol ``iteration_callback``: stores each iterate with its time; asks the
        plugin to stop (returns 1) once the time budget is spent."""

        def __init__(self, nx: int, ng: int, np_: int):
            ca.Callback.__init__(self)
            self.dims = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": np_}
            self.rows: list[tuple[float, list[np.ndarray]]] = []
            self.t0 = time.perf_counter()
            self.budget = math.inf
            self.hit = False
            self.construct("robobench_iteration_recorder", {})

        def reset(self, budget: float) -> None:
            self.rows = []
            self.budget = budget
            self.hit = False
            self.t0 = time.perf_counter()

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(self.dims.get(ca.nlpsol_out(i), 0), 1)

        def eval(self, arg: list[Any]) -> list[int]:
            t = time.perf_counter() - self.t0
            self.rows.append((t, [np.array(a, dtype=float).reshape(-1) for a in arg]))
            if t > self.budget:
                self.hit = True
                return [1]
            return [0]

    return _Recorder


_RECORDER_CLASS: type | None = None


def _recorder(nx: int, ng: int, np_: int) -> Any:
    global _RECORDER_CLASS
    if _RECORDER_CLASS is None:
        _RECORDER_CLASS = _make_recorder_class()
    return _RECORDER_CLASS(nx, ng, np_)


@dataclass
class _Built:
    """A compiled plugin solver and what it was built from (held, so identity stays valid)."""

    sym_f: Any
    solver: Any
    recorder: Any


@dataclass
class Reorder:
    """How a plugin sees the NLP when it needs another order (Fatrop's stage order): its x is
    ``x[var]``, its g is ``row_scale * g[row]``; results are mapped back before any check."""

    var: np.ndarray
    row: np.ndarray
    row_scale: np.ndarray

    def to_plugin(self, args: dict[str, Any]) -> dict[str, Any]:
        out = dict(args)
        for k in ("x0", "lbx", "ubx", "lam_x0"):
            if k in out:
                out[k] = np.asarray(out[k], float)[self.var]
        lo, hi = np.asarray(out["lbg"], float)[self.row], np.asarray(out["ubg"], float)[self.row]
        neg = self.row_scale < 0
        out["lbg"] = np.where(neg, -hi, lo)
        out["ubg"] = np.where(neg, -lo, hi)
        if "lam_g0" in out:
            out["lam_g0"] = np.asarray(out["lam_g0"], float)[self.row] * self.row_scale
        return out

    def x_back(self, v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v)
        out[self.var] = v
        return out

    def g_back(self, lam: np.ndarray) -> np.ndarray:
        out = np.empty_like(lam)
        out[self.row] = lam * self.row_scale
        return out


_CACHE: OrderedDict[tuple[str, int, str], _Built] = OrderedDict()


def _vec(v: Any) -> np.ndarray:
    return np.array(v, dtype=float).reshape(-1)


class CasadiSolver(Solver):
    """Shared driver of the nlpsol adapters; subclasses say how to configure and read a plugin."""

    plugin: ClassVar[str] = ""
    #: whether the plugin calls ``iteration_callback`` (trace rows and the max_time guard)
    uses_callback: ClassVar[bool] = False
    #: iteration number of the first callback row (sqpmethod/ipopt report iteration 0 too)
    callback_first_iter: ClassVar[int] = 0
    #: sign the plugin's callback gives its multipliers relative to its final output
    callback_lam_sign: ClassVar[float] = 1.0

    # ------------------------------------------------------------------ capabilities
    @classmethod
    def available(cls) -> tuple[bool, str]:
        try:
            ca = _casadi()
        except Exception as exc:
            return False, f"casadi is not importable: {exc}"
        try:
            if ca.has_nlpsol(cls.plugin):
                return True, ""
        except Exception as exc:
            return False, f"casadi {ca.__version__}: nlpsol plugin {cls.plugin!r} failed: {exc}"
        return False, f"casadi {ca.__version__} cannot load the nlpsol plugin {cls.plugin!r}"

    @classmethod
    def plugin_version(cls) -> str:
        return ""

    @classmethod
    def versions(cls) -> tuple[str, str]:
        try:
            ca = _casadi()
        except Exception:
            return "", ""
        try:
            ver = cls.plugin_version()
        except Exception:
            ver = ""
        return ver or f"bundled with casadi {ca.__version__}", f"casadi {ca.__version__}"

    # ------------------------------------------------------------------ per-plugin hooks
    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        raise NotImplementedError

    def reorder(self, nlp: NLP, opts: dict[str, Any]) -> Reorder | None:
        """The order the plugin needs (None: the NLP's own); called before plugin_options."""
        return None

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        """One-to-one mapping; plugins with combined functions override."""
        def c(k: str) -> int:
            return int(stats.get(f"n_call_{k}", 0))

        return {"n_f": c("nlp_f"), "n_grad": c("nlp_grad_f"), "n_g": c("nlp_g"),
                "n_jac": c("nlp_jac_g"), "n_hess": c("nlp_hess_l")}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        unified = str(stats.get("unified_return_status", ""))
        if time_hit:
            return Status.TIME_LIMIT
        if stats.get("success"):
            return Status.CONVERGED
        return {"SOLVER_RET_LIMITED": Status.MAX_ITER,
                "SOLVER_RET_INFEASIBLE": Status.INFEASIBLE}.get(unified, Status.ERROR)

    def trace(self, nlp: NLP, stats: dict[str, Any], rows: list[tuple[float, list[np.ndarray]]]
              ) -> list[dict[str, float]]:
        """Trace rows from the callback's iterates (x, f, g, lam_x, lam_g, lam_p), computed
        with the uncounted evaluators."""
        out = []
        s = self.callback_lam_sign
        for k, (t, (x, _f, _g, lam_x, lam_g, _lp)) in enumerate(rows):
            if x.size != nlp.n or not np.all(np.isfinite(x)):
                continue
            out.append({"iteration": k + self.callback_first_iter, "f": nlp.f_raw(x),
                        "inf_pr": nlp.max_violation(x),
                        "inf_du": stationarity(nlp, x, s * lam_g, s * lam_x),
                        "n_grad": math.nan, "time": t})
        return out

    # ------------------------------------------------------------------ driver
    def _build(self, nlp: NLP, popts: dict[str, Any], order: Reorder | None = None) -> _Built:
        ca = _casadi()
        key = (self.plugin, id(nlp.sym_f), repr(sorted(popts.items())),
               None if order is None else "reordered")
        hit = _CACHE.get(key)
        if hit is not None and hit.sym_f is nlp.sym_f:
            _CACHE.move_to_end(key)
            return hit
        rec = _recorder(nlp.n, nlp.m, int(nlp.sym_p.numel())) if self.uses_callback else None
        full = dict(popts)
        if rec is not None:
            full["iteration_callback"] = rec
        problem = {"x": nlp.sym_x, "p": nlp.sym_p, "f": nlp.sym_f, "g": nlp.sym_g}
        if order is not None:
            problem["x"] = nlp.sym_x[order.var.tolist()]
            problem["g"] = nlp.sym_g[order.row.tolist()] * ca.DM(order.row_scale)
        solver = ca.nlpsol(f"robobench_{self.plugin}", self.plugin, problem, full)
        built = _Built(nlp.sym_f, solver, rec)
        _CACHE[key] = built
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
        return built

    def prepare(self, nlp: NLP, options: dict[str, Any] | None = None) -> None:
        """Build (and cache) the nlpsol a solve from a primal start with these options would
        build: constructing it differentiates the problem (seconds at N = 200), which a
        driver does once in the parent so that its forked runs find it built."""
        if not self.available()[0]:
            return
        opts = self.check_options(options or {})
        warm = resolve_warm(opts.get("warm", "none"), None, None)
        if warm == "primal-dual" and not self.accepts_duals:
            warm = "primal"
        order = self.reorder(nlp, opts)
        popts = {"print_time": bool(opts["verbose"]), **self.plugin_options(nlp, opts, warm)}
        with _quiet(not opts["verbose"]):
            self._build(nlp, popts, order)

    def _solve(self, nlp: NLP, x0: np.ndarray, lam_g0: np.ndarray | None,
               lam_x0: np.ndarray | None, opts: dict[str, Any]) -> Result:
        ok, why = self.available()
        if not ok:
            return Result(Status.ERROR, why, x0)
        warm = resolve_warm(opts.get("warm", "none"), lam_g0, lam_x0)
        if warm == "primal-dual" and not self.accepts_duals:
            warm = "primal"
        quiet = not opts["verbose"]
        order = self.reorder(nlp, opts)
        popts = {"print_time": bool(opts["verbose"]), **self.plugin_options(nlp, opts, warm)}
        try:
            with _quiet(quiet):
                built = self._build(nlp, popts, order)
        except Exception as exc:  # RuntimeError from casadi: bad option, unsupported problem
            return Result(Status.ERROR, f"{self.plugin} setup failed: {_short(exc)}", x0,
                          counters=self.counters({}), counting="plugin-stats")

        args: dict[str, Any] = {"x0": x0, "p": nlp.p, "lbx": nlp.lbx, "ubx": nlp.ubx,
                                "lbg": nlp.lbg, "ubg": nlp.ubg}
        if warm == "primal-dual":
            args["lam_g0"] = np.zeros(nlp.m) if lam_g0 is None else np.asarray(lam_g0, float)
            args["lam_x0"] = np.zeros(nlp.n) if lam_x0 is None else np.asarray(lam_x0, float)
        if order is not None:
            args = order.to_plugin(args)
        rec = built.recorder
        if rec is not None:
            rec.reset(opts["max_time"])
        sol = None
        err = ""
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            with _quiet(quiet):
                sol = built.solver(**args)
        except Exception as exc:  # casadi raises RuntimeError when a plugin fails hard
            err = _short(exc)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        try:
            stats = dict(built.solver.stats())
        except Exception as exc:  # seen: sqpmethod ending without a return status (casadi 3.8.2)
            stats = {}
            err = err or f"stats() failed after the solve: {_short(exc)}"

        raw = {k: int(v) for k, v in stats.items() if k.startswith("n_call_")}
        counters: dict[str, float] = dict(self.counters(stats))
        # wall time in the plugin's NLP functions (t_wall_nlp_f, t_wall_nlp_grad_f, ...): the
        # evaluation share of the solve, as nlp.Counters.eval_time measures it for the others
        t_eval = [float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_")]
        counters["eval_time"] = sum(t_eval) if t_eval else float("nan")
        time_hit = bool(rec is not None and rec.hit)
        rows = rec.rows if rec is not None else []
        specific: dict[str, Any] = {
            "plugin": self.plugin, "warm": warm, "plugin_stats": raw,
            "return_status": self.status_text(stats),
            "unified_return_status": str(stats.get("unified_return_status", "")),
            "success": bool(stats.get("success", False)),
            "plugin_options": _jsonable(popts),
        }
        specific.update(self.extra_specific(stats))
        iters = int(stats.get("iter_count", 0))
        if sol is not None and order is not None:
            sol = {"x": order.x_back(_vec(sol["x"])), "lam_x": order.x_back(_vec(sol["lam_x"])),
                   "lam_g": order.g_back(_vec(sol["lam_g"])), "f": sol["f"]}
        if sol is None or not stats:
            x_out = _vec(sol["x"]) if sol is not None else x0
            return Result(Status.ERROR, f"{self.plugin} failed: {err}", x_out, wall_time=wall,
                          cpu_time=cpu, counters=counters, counting="plugin-stats",
                          iterations=iters, trace=self.trace(nlp, stats, rows),
                          solver_specific=specific)
        x = _vec(sol["x"])
        status = self.status(stats, opts, time_hit, wall)
        msg = " / ".join(s for s in (specific["return_status"],
                                     specific["unified_return_status"]) if s)
        return Result(status=status, message=msg or "(no status reported)", x=x,
                      lam_g=_vec(sol["lam_g"]), lam_x=_vec(sol["lam_x"]),
                      f=float(_vec(sol["f"])[0]), iterations=iters, wall_time=wall,
                      cpu_time=cpu, counters=counters, counting="plugin-stats",
                      trace=self.trace(nlp, stats, rows), solver_specific=specific)

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {}

    def status_text(self, stats: dict[str, Any]) -> str:
        """The plugin's own status text (kept in Result.message)."""
        return str(stats.get("return_status", ""))


def _short(exc: BaseException) -> str:
    """CasADi errors repeat a call chain over several lines; keep the informative last one."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return f"{type(exc).__name__}: {lines[-1] if lines else exc!r}"


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = _jsonable(v)
        elif isinstance(v, (bool, int, float, str)):
            out[k] = v
        else:
            out[k] = repr(v)
    return out
