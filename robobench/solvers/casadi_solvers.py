"""CasADi ``nlpsol`` plugins: ipopt, sqpmethod, uno, alpaqa, fatrop.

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
import ctypes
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
from robobench.solvers.base import OptionSpec, Result, Solver, Status
from robobench.solvers.ipopt import (
    IPOPT_STATUS_BY_NAME,
    LINEAR_SOLVERS,
    WARM_CHOICES,
    WARM_DOC,
    ipopt_warm_options,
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


# ------------------------------------------------------------------------------------------
# ipopt
# ------------------------------------------------------------------------------------------
class CasadiIpopt(CasadiSolver):
    """Ipopt as bundled with CasADi (3.14.x), CasADi's own derivatives.

    Counting: n_f = nlp_f, n_grad = nlp_grad_f, n_g = nlp_g, n_jac = nlp_jac_g,
    n_hess = nlp_hess_l. CasADi's nlp_grad_f also outputs f as a by-product; it is not counted as
    an objective evaluation because Ipopt asks for f separately (eval_f), as it does via cyipopt.
    """

    name: ClassVar[str] = "casadi-ipopt"
    description: ClassVar[str] = "Ipopt bundled with CasADi (nlpsol 'ipopt')"
    plugin: ClassVar[str] = "ipopt"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = True
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_DOC, WARM_CHOICES),
        "mu_init": OptionSpec(float, 0.0, "initial barrier parameter; 0 = Ipopt's 0.1, or 1e-6 "
                              "for warm starts"),
        "linear_solver": OptionSpec(str, "default", "Ipopt's linear_solver ('default' = "
                                    "Ipopt's own choice, MUMPS in CasADi's build)",
                                    LINEAR_SOLVERS),
        "hessian": OptionSpec(str, "exact", "Ipopt's hessian_approximation",
                              ("exact", "limited-memory")),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _lib_version("ipopt")

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        # no max_wall_time: the iteration callback enforces max_time, so that the nlpsol built
        # once per problem before the runs (prepare) serves runs with any time budget
        ip: dict[str, Any] = {"tol": opts["tol"], "max_iter": opts["max_iter"],
                              "print_level": 5 if opts["verbose"] else 0,
                              "hessian_approximation": opts["hessian"]}
        if not opts["verbose"]:
            ip["sb"] = "yes"
        if opts["linear_solver"] != "default":
            ip["linear_solver"] = opts["linear_solver"]
        ip.update(ipopt_warm_options(warm, opts["mu_init"]))
        return {"ipopt": ip}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        return IPOPT_STATUS_BY_NAME.get(str(stats.get("return_status", "")), Status.ERROR)

    def trace(self, nlp: NLP, stats: dict[str, Any], rows: list[tuple[float, list[np.ndarray]]]
              ) -> list[dict[str, float]]:
        """Ipopt's own per-iteration values (the same ones its log prints), timed by the
        callback rows (one per iteration, iteration 0 included)."""
        it = stats.get("iterations") or {}
        obj = list(it.get("obj", []))
        if not obj:
            return super().trace(nlp, stats, rows)
        out = []
        for k, fk in enumerate(obj):
            out.append({"iteration": k, "f": float(fk),
                        "inf_pr": float(it["inf_pr"][k]), "inf_du": float(it["inf_du"][k]),
                        "n_grad": math.nan,
                        "time": rows[k][0] if k < len(rows) else math.nan,
                        "mu": float(it["mu"][k])})
        return out


# ------------------------------------------------------------------------------------------
# sqpmethod
# ------------------------------------------------------------------------------------------
QPSOLVERS = ("qrqp", "qpoases", "osqp")
_QP_QUIET: dict[str, dict[str, Any]] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "qpoases": {"printLevel": "none"},
    "osqp": {"osqp": {"verbose": False}},
}


class CasadiSqpmethod(CasadiSolver):
    """CasADi's own SQP (line search, exact Hessian by default) with a chosen QP solver.

    Counting: sqpmethod evaluates f and g together (nlp_fg, at line-search trial points) and
    f, grad f, g and the Jacobian together (nlp_jac_fg, at accepted points; its f and g are what
    the method uses there). So n_f = n_g = nlp_fg + nlp_jac_fg, n_grad = n_jac = nlp_jac_fg,
    n_hess = nlp_hess_l.
    """

    name: ClassVar[str] = "casadi-sqpmethod"
    description: ClassVar[str] = "CasADi sqpmethod (SQP, exact Hessian) with a QP solver"
    plugin: ClassVar[str] = "sqpmethod"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = True
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", "warm start: 'primal-dual' passes the multipliers as "
                           "sqpmethod's initial ones; 'none' and 'primal' start from x0 only; "
                           "'auto' = 'primal-dual' when multipliers are given", WARM_CHOICES),
        "qpsol": OptionSpec(str, "qrqp", "QP solver of the subproblems", QPSOLVERS),
        "hessian": OptionSpec(str, "exact", "sqpmethod's hessian_approximation",
                              ("exact", "limited-memory")),
        "convexify": OptionSpec(str, "none", "convexify_strategy for the exact Hessian "
                                "('none' = CasADi's default: the indefinite Hessian goes to the "
                                "QP solver as is)",
                                ("none", "eigen-clip", "eigen-reflect", "regularize")),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _casadi().__version__

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        v = bool(opts["verbose"])
        qp = {} if v else dict(_QP_QUIET.get(opts["qpsol"], {}))
        qp["error_on_fail"] = False  # a failed QP ends the SQP with a status, not an exception
        return {"qpsol": opts["qpsol"], "qpsol_options": qp, "max_iter": opts["max_iter"],
                "tol_pr": opts["tol"], "tol_du": opts["tol"],
                "hessian_approximation": opts["hessian"],
                "print_iteration": v, "print_header": v, "print_status": v,
                **({} if opts["convexify"] == "none" or opts["hessian"] != "exact"
                   else {"convexify_strategy": opts["convexify"]})}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        fg = int(stats.get("n_call_nlp_fg", 0))
        jfg = int(stats.get("n_call_nlp_jac_fg", 0))
        return {"n_f": fg + jfg, "n_grad": jfg, "n_g": fg + jfg, "n_jac": jfg,
                "n_hess": int(stats.get("n_call_nlp_hess_l", 0))}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        rs = str(stats.get("return_status", ""))
        if rs == "Solve_Succeeded" or (stats.get("success") and not rs):
            return Status.CONVERGED
        if rs == "Maximum_Iterations_Exceeded":
            return Status.MAX_ITER
        if str(stats.get("unified_return_status", "")) == "SOLVER_RET_INFEASIBLE":
            return Status.INFEASIBLE
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_qp": int(stats.get("n_call_QP", 0))}


# ------------------------------------------------------------------------------------------
# uno
# ------------------------------------------------------------------------------------------
UNO_PRESETS = ("filtersqp", "ipopt", "funnelsqp", "filterslp")


class CasadiUno(CasadiSolver):
    """Uno (unified SQP / interior-point framework) through CasADi, with a preset.

    Counting: one-to-one (nlp_f, nlp_grad_f, nlp_g, nlp_jac_g, nlp_hess_l); a Lagrangian
    gradient (nlp_grad_l, grad f + J' lam) counts once in n_grad and once in n_jac. The SQP
    presets solve their QPs with BQPD, which needs only Hessian-vector products
    (fwd1_nlp_grad_l): those are not Hessian evaluations and are reported separately as
    ``solver_specific["n_hess_prod"]``.

    Warm starts: the plugin accepts lam_g0/lam_x0 but (observed with Uno 2.7.2, all presets)
    does not use them, so this adapter declares no dual warm start.
    """

    name: ClassVar[str] = "casadi-uno"
    description: ClassVar[str] = "Uno through CasADi (preset filtersqp, ipopt, ...)"
    plugin: ClassVar[str] = "uno"
    accepts_duals: ClassVar[bool] = False
    uses_callback: ClassVar[bool] = True
    callback_first_iter: ClassVar[int] = 1
    #: CasADi's uno plugin hands its callback Uno's own multipliers (Uno's Lagrangian is
    #: f - lam' g); only the final output is converted to CasADi's sign (observed, 3.8.2)
    callback_lam_sign: ClassVar[float] = -1.0
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", WARM_PRIMAL_DOC, WARM_PRIMAL_CHOICES),
        "preset": OptionSpec(str, "filtersqp", "Uno preset (filtersqp = trust-region filter "
                             "SQP with BQPD, CasADi's default; ipopt = line-search filter "
                             "interior point)", UNO_PRESETS),
    }

    @classmethod
    def plugin_version(cls) -> str:
        lib = ctypes.CDLL(os.path.join(_casadi_dir(), "libuno.so"))
        v = [ctypes.c_int32(), ctypes.c_int32(), ctypes.c_int32()]
        lib.uno_get_version(*(ctypes.byref(a) for a in v))
        return ".".join(str(a.value) for a in v)

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        uno = {"preset": opts["preset"], "logger": "INFO" if opts["verbose"] else "SILENT",
               "print_solution": False, "primal_tolerance": opts["tol"],
               "dual_tolerance": opts["tol"], "max_iterations": opts["max_iter"],
               "time_limit": opts["max_time"]}  # Uno's time limit is CPU time
        return {"uno": uno}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        c = super().counters(stats)
        gl = int(stats.get("n_call_nlp_grad_l", 0))
        c["n_grad"] += gl
        c["n_jac"] += gl
        return c

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if time_hit:
            return Status.TIME_LIMIT
        rs = str(stats.get("return_status", ""))
        if rs == "Converged with feasible KKT point":
            return Status.CONVERGED
        if rs == "Converged with feasible FJ point":
            return Status.ACCEPTABLE  # Fritz John point: multipliers of f may be zero
        if rs in ("Converged with infeasible stationary point",
                  "Terminated with infeasible small step"):
            return Status.INFEASIBLE
        if str(stats.get("unified_return_status", "")) == "SOLVER_RET_LIMITED" \
                or rs == "Terminated with not optimal point":
            if int(stats.get("iter_count", 0)) >= opts["max_iter"]:
                return Status.MAX_ITER
            if wall >= opts["max_time"]:
                return Status.TIME_LIMIT
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_hess_prod": int(stats.get("n_call_fwd1_nlp_grad_l", 0)),
                "uno_primal_infeasibility": float(stats.get("primal_infeasbility", math.nan)),
                "uno_stationarity": float(stats.get("stationarity", math.nan)),
                "uno_complementarity": float(stats.get("complementarity", math.nan))}


# ------------------------------------------------------------------------------------------
# alpaqa
# ------------------------------------------------------------------------------------------
class CasadiAlpaqa(CasadiSolver):
    """alpaqa: augmented Lagrangian (ALM) outer loop, PANOC + L-BFGS inner solver.

    Counting, by what each plugin function evaluates: nlp_psi is the augmented Lagrangian value
    (one f and one g), nlp_grad_psi its value and gradient (f, g, grad f and a product J' y),
    nlp_grad_L the Lagrangian gradient (grad f and J' y). So n_f = nlp_f + nlp_psi +
    nlp_grad_psi, n_g = nlp_g + nlp_psi + nlp_grad_psi, n_grad = nlp_grad_f + nlp_grad_psi +
    nlp_grad_L, n_jac = nlp_jac_g + nlp_grad_psi + nlp_grad_L (a vector-Jacobian product counted
    as one Jacobian evaluation), n_hess = nlp_hess_L + nlp_hess_psi (products reported apart).

    The plugin reports no iteration count and calls no iteration callback: iterations = 0 and
    the trace is empty. It uses lam_g0 as its initial multiplier estimate y (bound multipliers
    are not an input of ALM/PANOC); its lam_x output is CasADi's reconstruction.
    """

    name: ClassVar[str] = "casadi-alpaqa"
    description: ClassVar[str] = "alpaqa (ALM + PANOC/L-BFGS) through CasADi"
    plugin: ClassVar[str] = "alpaqa"
    accepts_duals: ClassVar[bool] = True
    uses_callback: ClassVar[bool] = False
    options: ClassVar[dict[str, OptionSpec]] = {
        "warm": OptionSpec(str, "auto", "warm start: 'primal-dual' passes lam_g0 as ALM's "
                           "initial y; 'auto' = 'primal-dual' when multipliers are given",
                           WARM_CHOICES),
        "inner_max_iter": OptionSpec(int, 0, "PANOC iteration limit per ALM subproblem "
                                     "(0 = the plugin's default)"),
        "lbfgs_memory": OptionSpec(int, 0, "L-BFGS memory of PANOC (0 = the plugin's default)"),
    }

    @classmethod
    def plugin_version(cls) -> str:
        return _lib_version("alpaqa")

    def plugin_options(self, nlp: NLP, opts: dict[str, Any], warm: str) -> dict[str, Any]:
        alm = {"tolerance": opts["tol"], "dual_tolerance": opts["tol"],
               "max_iter": opts["max_iter"], "max_time": opts["max_time"],
               "print_interval": 1 if opts["verbose"] else 0}
        panoc: dict[str, Any] = {"print_interval": 0}
        if opts["inner_max_iter"] > 0:
            panoc["max_iter"] = opts["inner_max_iter"]
        al: dict[str, Any] = {"alm": alm, "panoc": panoc}
        if opts["lbfgs_memory"] > 0:
            al["lbfgs"] = {"memory": opts["lbfgs_memory"]}
        return {"alpaqa": al}

    def counters(self, stats: dict[str, Any]) -> dict[str, int]:
        def c(k: str) -> int:
            return int(stats.get(f"n_call_{k}", 0))

        psi, gpsi, gl = c("nlp_psi"), c("nlp_grad_psi"), c("nlp_grad_L")
        return {"n_f": c("nlp_f") + psi + gpsi, "n_grad": c("nlp_grad_f") + gpsi + gl,
                "n_g": c("nlp_g") + psi + gpsi, "n_jac": c("nlp_jac_g") + gpsi + gl,
                "n_hess": c("nlp_hess_L") + c("nlp_hess_psi")}

    def status(self, stats: dict[str, Any], opts: dict[str, Any], time_hit: bool,
               wall: float) -> Status:
        if stats.get("success"):
            return Status.CONVERGED
        unified = str(stats.get("unified_return_status", ""))
        if unified == "SOLVER_RET_LIMITED":  # ALM max_iter or max_time: tell them by the clock
            return Status.TIME_LIMIT if wall >= 0.99 * opts["max_time"] else Status.MAX_ITER
        return Status.ERROR

    def extra_specific(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {"n_hess_prod": int(stats.get("n_call_nlp_hess_L_prod", 0))
                + int(stats.get("n_call_nlp_hess_psi_prod", 0)),
                "iterations_reported": False}


# fatrop lives in its own module (stage structure); re-exported for the registry's path
from robobench.solvers.casadi_fatrop import FATROP_STATUS, CasadiFatrop  # noqa: E402

__all__ = ["FATROP_STATUS", "CasadiAlpaqa", "CasadiFatrop", "CasadiIpopt", "CasadiSolver",
           "CasadiSqpmethod", "CasadiUno"]
