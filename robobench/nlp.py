"""The NLP contract every solver sees, and the counted evaluators behind it.

Standard form::

    min f(x)   s.t.   lbg <= g(x) <= ubg,   lbx <= x <= ubx      (equality rows: lbg == ubg)

A problem module describes its problem once, as CasADi expressions, in a :class:`ProblemDef`.
:func:`compile_nlp` transcribes the declared complementarity pairs with a chosen formulation,
differentiates exactly with CasADi and compiles numeric evaluators. The evaluators run through
CasADi's zero-copy buffer interface (a Python call costs well under a microsecond of overhead
instead of tens), because the AL solver and the Python adapters call them in tight loops and the
benchmark should time the solvers, not marshalling.

Every public evaluator bumps one field of :class:`Counters`; the runner resets them before each
solve. "Gradient evaluations", the study's metric, is ``n_grad``. Verification (kkt.py) uses the
``*_raw`` evaluators, which do not count, so checking a point never inflates a solver's numbers.

Optional structure, for problems that have it (others are unchanged):

- ``ProblemDef.elements`` (:mod:`robobench.nlp_elements`): blocks of expressions repeated at
  many places (the collocation's intervals). The NLP differentiates each block once in its local
  variables, maps the derivative Functions over the places and scatters the nonzeros into the
  global patterns, instead of differentiating the whole graph: the same numbers, built in time
  that grows with the block, not with the whole problem.
- ``ProblemDef.stages`` (:class:`robobench.nlp_stages.StageSpec`), checked against the
  compiled sparsity into ``NLP.stages`` (:class:`robobench.nlp_stages.Stages`): per stage the
  state at the grid point, the other variables, the rows closing the gap to the next stage and
  the rows of the stage; ordered stage by stage. None (with ``NLP.stages_reason``) where the
  problem declares none or the declaration does not hold.

Sign convention for multipliers (CasADi's, used everywhere in robobench)::

    L = f + lam_g' g + lam_x' x,   lam > 0 where an upper bound is active, < 0 at a lower bound.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

INF = math.inf

#: Half-width of the box used to draw random starts for variables whose bounds are infinite,
#: around the problem's default start, unless the problem declares its own start box.
DEFAULT_START_RADIUS = 1.0

FORMULATIONS = ("product-eq", "product-ineq", "scholtes", "lin-fukushima", "fischer-burmeister")
"""Complementarity transcriptions known to :func:`compile_nlp` (``name`` or ``name:eps``).
``relax-homotopy`` is a sequence of ``scholtes`` solves and is driven by the runner."""

DEFAULT_EPS = {"scholtes": 1e-8, "lin-fukushima": 1e-4, "fischer-burmeister": 0.0}


# --------------------------------------------------------------------------------------------
# counters
# --------------------------------------------------------------------------------------------
@dataclass
class Counters:
    """Evaluation counts of one solve: a plain record, bumped by the evaluators only.

    ``eval_time`` is the wall time spent inside the counted evaluators (seconds): the share of
    a solve that is the problem's own work, against which a solver's linear algebra and
    bookkeeping are measured (the "evaluation floor" of the scaling study).
    """

    n_f: int = 0
    n_grad: int = 0
    n_g: int = 0
    n_jac: int = 0
    n_hess: int = 0
    eval_time: float = 0.0

    def reset(self) -> None:
        self.n_f = self.n_grad = self.n_g = self.n_jac = self.n_hess = 0
        self.eval_time = 0.0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)

    def add(self, other: dict[str, float] | Counters) -> None:
        """Accumulate another record (used by homotopies that chain several solves); a NaN
        eval_time (a plugin that does not time its evaluations) makes the total NaN."""
        d = other.as_dict() if isinstance(other, Counters) else other
        for k, v in d.items():
            if k == "eval_time":
                self.eval_time += float(v)
            else:
                setattr(self, k, getattr(self, k) + int(v))


# --------------------------------------------------------------------------------------------
# problem definition (symbolic)
# --------------------------------------------------------------------------------------------
@dataclass
class ProblemDef:
    """What a problem module hands over: symbolic, solver-agnostic, not yet transcribed.

    ``p`` is a parameter symbol (possibly empty) with nominal value ``p0``; the cost's reference
    lives there so that :meth:`NLP.disturb` can move it without recompiling. ``comp_G``/``comp_H``
    declare complementarity pairs ``0 <= G_k ⟂ H_k >= 0``; the bounds ``G >= 0`` and ``H >= 0``
    need not appear in ``g`` (the formulation adds them, as variable bounds when ``G_k`` is a
    plain variable, as rows otherwise).
    """

    name: str
    family: str
    x: ca.SX | ca.MX
    f: ca.SX | ca.MX
    g: ca.SX | ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    x0: np.ndarray
    p: ca.SX | ca.MX | None = None
    p0: np.ndarray | None = None
    comp_G: ca.SX | ca.MX | None = None
    comp_H: ca.SX | ca.MX | None = None
    robot: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    #: box for random starts (defaults: finite bounds, else x0 +- DEFAULT_START_RADIUS)
    start_lb: np.ndarray | None = None
    start_ub: np.ndarray | None = None
    #: indices of ``p`` that :meth:`NLP.disturb` perturbs (default: all of them)
    disturb_idx: np.ndarray | None = None
    #: scale of a unit disturbance of ``p[disturb_idx]`` (default: max(1, ||p0[idx]||))
    disturb_scale: float | None = None
    #: best known objective value (MPCC test sets, analytic optima), or None
    f_best: float | None = None
    #: names of variable blocks, for figures: name -> index array into x
    var_blocks: dict[str, np.ndarray] = field(default_factory=dict)
    #: free-form data a problem wants to keep for plots (times, frame names, ...)
    info: dict[str, Any] = field(default_factory=dict)
    #: optional blocks repeated over the problem (robobench.nlp_elements.Element), which the
    #: NLP differentiates locally: f, g, comp_G and comp_H above stay the whole problem, and
    #: ``f_rest`` is the part of f that no element holds (None: 0)
    elements: list[Any] = field(default_factory=list)
    f_rest: Any = None
    #: optional stage structure of an optimal-control problem
    #: (robobench.nlp_stages.StageSpec); the NLP checks it into ``NLP.stages``
    stages: Any = None


@dataclass(frozen=True)
class NLPMeta:
    """Immutable sizes and bound classification, derived once at compile time."""

    name: str
    family: str
    robot: str
    formulation: str
    n: int
    m: int
    n_eq: int
    n_ineq: int
    n_comp: int
    nnz_jac: int
    nnz_hess: int
    params: tuple[tuple[str, Any], ...]
    f_best: float | None


def as_vector(a: Any, n: int, name: str) -> np.ndarray:
    """A float vector of length n (a scalar is broadcast); ValueError naming ``name``."""
    v = np.asarray(a, dtype=float).reshape(-1)
    if v.size == 1 and n != 1:
        v = np.full(n, float(v[0]))
    if v.size != n:
        raise ValueError(f"{name} has {v.size} entries, expected {n}")
    return v


def parse_formulation(spec: str) -> tuple[str, float]:
    """``'scholtes:1e-6'`` -> ``('scholtes', 1e-6)``; unknown names raise ValueError."""
    name, _, eps = spec.partition(":")
    name = name.strip()
    if name not in FORMULATIONS:
        raise ValueError(f"unknown complementarity formulation {spec!r}; known: "
                         + ", ".join(FORMULATIONS) + ", relax-homotopy")
    if eps:
        try:
            value = float(eps)
        except ValueError:
            raise ValueError(f"formulation {spec!r}: eps must be a number") from None
        if value < 0:
            raise ValueError(f"formulation {spec!r}: eps must be >= 0")
        if name in ("product-eq", "product-ineq"):
            raise ValueError(f"formulation {name!r} takes no eps")
    else:
        value = DEFAULT_EPS.get(name, 0.0)
    return name, value


# --------------------------------------------------------------------------------------------
# compiled evaluators
# --------------------------------------------------------------------------------------------
class _Buffered:
    """A CasADi Function evaluated in place through its buffer interface.

    Inputs are copied into preallocated arrays (the buffer keeps pointers to them, so they must
    never be rebound), and outputs are the nonzeros of each result in CasADi's column-major
    sparsity order.
    """

    def __init__(self, fun: ca.Function):
        self.fun = fun
        self._args = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self._res = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        self._buf, self._trigger = fun.buffer()
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self._args, args, strict=True):
            dst[:] = src
        self._trigger()
        return self._res

    def __getstate__(self) -> dict:
        return {"fun": self.fun.serialize()}

    def __setstate__(self, state: dict) -> None:
        self.__init__(ca.Function.deserialize(state["fun"]))


def _triplets(spars: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = spars.get_triplet()
    return np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)


class NLP:
    """A compiled, counted NLP in standard form (see module docstring).

    Use the public evaluators from solvers; they count. The ``*_raw`` ones are for verification
    and plotting. Sparsity patterns are fixed: ``jac_rows/jac_cols`` and ``hess_rows/hess_cols``
    (lower triangle) give the coordinates of the nonzero vectors that ``jac_values`` and
    ``hess_values`` return.
    """

    def __init__(self, definition: ProblemDef, formulation: str = "product-eq"):
        self.definition = definition
        self.formulation = formulation
        form_name, eps = parse_formulation(formulation)
        d = definition
        x = d.x
        sym = type(x)
        n = x.numel()
        if x.size2() != 1:
            raise ValueError("x must be a column vector")
        p = d.p if d.p is not None and d.p.numel() > 0 else sym(0, 1)
        p0 = np.zeros(0) if d.p0 is None else np.asarray(d.p0, float).reshape(-1)
        if p0.size != p.numel():
            raise ValueError(f"p0 has {p0.size} entries, p has {p.numel()}")
        eps_sym = sym.sym("eps_comp")
        lbx = as_vector(d.lbx, n, "lbx").copy()
        ubx = as_vector(d.ubx, n, "ubx").copy()
        g = d.g if d.g is not None and d.g.numel() > 0 else sym(0, 1)
        m0 = g.numel()
        lbg = list(as_vector(d.lbg, m0, "lbg"))
        ubg = list(as_vector(d.ubg, m0, "ubg"))
        rows = [g]

        G = d.comp_G if d.comp_G is not None else sym(0, 1)
        H = d.comp_H if d.comp_H is not None else sym(0, 1)
        if G.numel() != H.numel():
            raise ValueError("comp_G and comp_H must have the same length")
        n_comp = G.numel()
        self.comp_row_start = m0
        #: where each pair's side went: (side 0 = G / 1 = H, k, j) for a side that is the plain
        #: variable x_j (its bound 0 is that side's >= 0), and the rows comp_row_start, ... in
        #: order for the others, as (side, k)
        self.comp_plain: list[tuple[int, int, int]] = []
        self.comp_side_rows: list[tuple[int, int]] = []
        if n_comp:
            index_of = _symbol_index(x)
            for s_i, side in enumerate((G, H)):
                entries = ca.vertsplit(side) if isinstance(side, ca.SX) else [
                    side[k] for k in range(n_comp)]
                for k in range(n_comp):
                    j = _plain_variable_index(entries[k], x, index_of)
                    if j is not None:
                        lbx[j] = max(lbx[j], 0.0)
                        self.comp_plain.append((s_i, k, j))
                    else:
                        self.comp_side_rows.append((s_i, k))
                        rows.append(entries[k])
                        lbg.append(0.0)
                        ubg.append(INF)
        #: rows from here to m transcribe G*H (product, relaxation or smoothing rows); kkt.py
        #: measures their feasibility on the pairs themselves (the MPCC residual)
        self.comp_product_start = len(lbg)
        #: the same per side as (kind, index): ("x", j) for a plain variable, ("g", i) for a row
        #: G_k >= 0; and the transcription's first n_comp rows (the products of
        #: product-eq/-ineq). Used by al's complementarity end game.
        self.comp_sides: tuple[list[tuple[str, int]], list[tuple[str, int]]] = (
            [("", -1)] * n_comp, [("", -1)] * n_comp)
        for s_i, k, j in self.comp_plain:
            self.comp_sides[s_i][k] = ("x", j)
        for pos, (s_i, k) in enumerate(self.comp_side_rows):
            self.comp_sides[s_i][k] = ("g", m0 + pos)
        self.comp_form_rows: list[int] = list(range(self.comp_product_start,
                                                     self.comp_product_start + n_comp))
        if n_comp:
            for expr, lo, hi in _formulation_rows(form_name, G, H, eps_sym):
                rows.append(expr)
                lbg += [lo] * n_comp
                ubg += [hi] * n_comp
        gfull = ca.vertcat(*rows)
        m = gfull.numel()
        self.lbg = np.asarray(lbg, float)
        self.ubg = np.asarray(ubg, float)
        self.lbx, self.ubx = lbx, ubx
        self.x0 = as_vector(d.x0, n, "x0")
        self.eps_comp = float(eps)
        self._pfull0 = np.concatenate([p0, [self.eps_comp]])
        self.p = self._pfull0.copy()
        pfull = ca.vertcat(p, eps_sym)

        sigma = sym.sym("sigma")
        lam = sym.sym("lam_g", m)
        f = d.f
        if d.elements:
            funs = self._element_derivatives(form_name, x, p, eps_sym, gfull, G, H, m0)
        else:
            lag = sigma * f + (ca.dot(lam, gfull) if m else 0)
            funs = {"grad_f": ca.Function("grad_f", [x, pfull], [ca.gradient(f, x)]),
                    "jac_g": ca.Function("jac_g", [x, pfull], [ca.jacobian(gfull, x)]),
                    "hess_lag": ca.Function("hess_lag", [x, pfull, sigma, lam],
                                            [ca.tril(ca.hessian(lag, x)[0])]),
                    "comp_jac": ca.Function("comp_jac", [x, pfull],
                                            [ca.jacobian(G, x), ca.jacobian(H, x)])}
        self._f = _Buffered(ca.Function("f", [x, pfull], [f]))
        self._grad = _Buffered(funs["grad_f"])
        self._g = _Buffered(ca.Function("g", [x, pfull], [gfull]))
        jac_fun = funs["jac_g"]
        self._jac = _Buffered(jac_fun)
        hess_fun = funs["hess_lag"]
        self._hess = _Buffered(hess_fun)
        self.jac_rows, self.jac_cols = _triplets(jac_fun.sparsity_out(0))
        self.hess_rows, self.hess_cols = _triplets(hess_fun.sparsity_out(0))
        self._comp = _Buffered(ca.Function("comp", [x, pfull], [G, H]))
        # the pairs' Jacobians, for the MPCC's own stationarity test (kkt_mpcc.py)
        comp_jac = funs["comp_jac"]
        self._comp_jac = _Buffered(comp_jac)
        self._comp_jac_pattern = [_triplets(comp_jac.sparsity_out(i)) for i in range(2)]

        # symbolic pieces kept for CasADi-based solver plugins (they differentiate themselves)
        self.sym_x, self.sym_p, self.sym_f, self.sym_g = x, pfull, f, gfull
        self.counters = Counters()
        eq = self.lbg == self.ubg
        self.meta = NLPMeta(
            name=d.name, family=d.family, robot=d.robot, formulation=formulation, n=n, m=m,
            n_eq=int(eq.sum()), n_ineq=int((~eq).sum()), n_comp=n_comp,
            nnz_jac=int(self.jac_rows.size), nnz_hess=int(self.hess_rows.size),
            params=tuple(sorted(d.params.items())), f_best=d.f_best,
        )
        #: stage structure for OCP solvers (robobench.nlp_stages.Stages), or None; the
        #: reason why a declared structure was refused in ``stages_reason``
        self.stages: Any = None
        self.stages_reason = "" if d.stages is None else "not derived"
        if d.stages is not None:
            from robobench.nlp_stages import derive_stages

            self.stages, self.stages_reason = derive_stages(
                d.stages, n, m, self.jac_rows, self.jac_cols, self.hess_rows, self.hess_cols)
        if np.any(self.lbx > self.ubx) or np.any(self.lbg > self.ubg):
            raise ValueError(f"{d.name}: a lower bound exceeds its upper bound")
        self._rng_box = self._start_box()

    def _element_derivatives(self, form_name: str, x: Any, p: Any, eps: Any, gfull: Any,
                             G: Any, H: Any, m0: int) -> dict[str, Any]:
        """Derivatives assembled from the definition's elements (robobench.nlp_elements):
        the same numbers as differentiating the whole problem, built in a fraction of the
        time."""
        from robobench import nlp_elements as ne

        d = self.definition
        plain = {(s_i, k) for s_i, k, _ in self.comp_plain}
        side_row = {sk: m0 + pos for pos, sk in enumerate(self.comp_side_rows)}
        n_comp = G.numel()
        el_rows = [ne.element_rows(
            el, lambda s_i, k: (s_i, k) in plain, side_row,
            lambda Gl, Hl: [e for e, _, _ in _formulation_rows(form_name, Gl, Hl, eps)],
            n_comp, self.comp_product_start) for el in d.elements]
        f_rest = d.f_rest if d.f_rest is not None else 0
        return ne.derivative_functions(d.elements, el_rows, x, p, eps, f_rest, gfull, G, H)

    # ---------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        return self.meta.n

    @property
    def m(self) -> int:
        return self.meta.m

    @property
    def name(self) -> str:
        return self.meta.name

    @property
    def is_eq(self) -> np.ndarray:
        return self.lbg == self.ubg

    # ---------------------------------------------------------------- counted evaluators
    def f(self, x: np.ndarray) -> float:
        t0 = time.perf_counter()
        out = float(self._f(x, self.p)[0][0])
        c = self.counters
        c.n_f += 1
        c.eval_time += time.perf_counter() - t0
        return out

    def grad(self, x: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        out = self._grad(x, self.p)[0].copy()
        c = self.counters
        c.n_grad += 1
        c.eval_time += time.perf_counter() - t0
        return out

    def g(self, x: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        out = self._g(x, self.p)[0].copy()
        c = self.counters
        c.n_g += 1
        c.eval_time += time.perf_counter() - t0
        return out

    def jac_values(self, x: np.ndarray) -> np.ndarray:
        """Nonzeros of the constraint Jacobian, at (jac_rows, jac_cols)."""
        t0 = time.perf_counter()
        out = self._jac(x, self.p)[0].copy()
        c = self.counters
        c.n_jac += 1
        c.eval_time += time.perf_counter() - t0
        return out

    def jac(self, x: np.ndarray) -> sp.csr_matrix:
        """Constraint Jacobian as scipy.sparse CSR (m x n), fixed pattern."""
        return sp.csr_matrix((self.jac_values(x), (self.jac_rows, self.jac_cols)),
                             shape=(self.m, self.n))

    def hess_values(self, x: np.ndarray, lam_g: np.ndarray, sigma: float = 1.0) -> np.ndarray:
        """Nonzeros of the lower triangle of sigma*H_f + sum lam_i H_gi (hess_rows, hess_cols)."""
        t0 = time.perf_counter()
        lam = np.zeros(self.m) if lam_g is None else lam_g
        out = self._hess(x, self.p, np.array([sigma]), lam)[0].copy()
        c = self.counters
        c.n_hess += 1
        c.eval_time += time.perf_counter() - t0
        return out

    def hess_lag(self, x: np.ndarray, lam_g: np.ndarray, sigma: float = 1.0,
                 lower: bool = False) -> sp.csr_matrix:
        """Hessian of the Lagrangian, full symmetric (default) or its lower triangle."""
        v = self.hess_values(x, lam_g, sigma)
        return _sym_from_lower(v, self.hess_rows, self.hess_cols, self.n, lower)

    # ---------------------------------------------------------------- uncounted (verification)
    def f_raw(self, x: np.ndarray) -> float:
        return float(self._f(x, self.p)[0][0])

    def grad_raw(self, x: np.ndarray) -> np.ndarray:
        return self._grad(x, self.p)[0].copy()

    def g_raw(self, x: np.ndarray) -> np.ndarray:
        return self._g(x, self.p)[0].copy()

    def jac_raw(self, x: np.ndarray) -> sp.csr_matrix:
        v = self._jac(x, self.p)[0].copy()
        return sp.csr_matrix((v, (self.jac_rows, self.jac_cols)), shape=(self.m, self.n))

    def hess_lag_raw(self, x: np.ndarray, lam_g: np.ndarray, sigma: float = 1.0) -> sp.csr_matrix:
        v = self._hess(x, self.p, np.array([sigma]), lam_g)[0].copy()
        return _sym_from_lower(v, self.hess_rows, self.hess_cols, self.n, False)

    def max_violation(self, x: np.ndarray) -> float:
        """Max violation of the bounds and constraints at x (uncounted: for trace rows)."""
        v = float(np.max(np.maximum(0.0, np.maximum(self.lbx - x, x - self.ubx)), initial=0.0))
        if self.m:
            g = self.g_raw(x)
            v = max(v, float(np.max(np.maximum(0.0, np.maximum(self.lbg - g, g - self.ubg)),
                                    initial=0.0)))
        return v

    def comp_values(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The declared complementarity pair values (G(x), H(x)); never counted."""
        G, H = self._comp(x, self.p)
        return G.copy(), H.copy()

    def comp_jacobians(self, x: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Jacobians of the pair sides G(x) and H(x) (n_comp x n, sparse); never counted."""
        vals = self._comp_jac(x, self.p)
        return tuple(sp.csr_matrix((v.copy(), rc), shape=(self.meta.n_comp, self.n))
                     for v, rc in zip(vals, self._comp_jac_pattern, strict=True))

    def comp_residual(self, x: np.ndarray) -> float:
        """max_k |min(G_k, H_k)|, 0 for problems without complementarity."""
        if self.meta.n_comp == 0:
            return 0.0
        G, H = self.comp_values(x)
        return float(np.max(np.abs(np.minimum(G, H))))

    # ---------------------------------------------------------------- starts, disturbances
    def _start_box(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.definition
        lo = np.where(np.isfinite(self.lbx), self.lbx, self.x0 - DEFAULT_START_RADIUS)
        hi = np.where(np.isfinite(self.ubx), self.ubx, self.x0 + DEFAULT_START_RADIUS)
        # one-sided bounds: a box of width 2*radius starting at the finite bound
        lo = np.where(np.isfinite(self.lbx) & ~np.isfinite(self.ubx), self.lbx, lo)
        hi = np.where(np.isfinite(self.lbx) & ~np.isfinite(self.ubx),
                      self.lbx + 2 * DEFAULT_START_RADIUS, hi)
        lo = np.where(~np.isfinite(self.lbx) & np.isfinite(self.ubx),
                      self.ubx - 2 * DEFAULT_START_RADIUS, lo)
        if d.start_lb is not None:
            lo = as_vector(d.start_lb, self.n, "start_lb")
        if d.start_ub is not None:
            hi = as_vector(d.start_ub, self.n, "start_ub")
        return lo, hi

    def random_start(self, seed: int) -> np.ndarray:
        """Uniform in the start box: the finite bounds; for an infinite bound, the problem's
        declared start box or x0 +- DEFAULT_START_RADIUS (one-sided: [l, l + 2r] / [u - 2r, u])."""
        lo, hi = self._rng_box
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0B0B]))
        return lo + (hi - lo) * rng.random(self.n)

    def disturb(self, d: float, seed: int) -> NLP:
        """A copy whose cost reference is moved by a relative amount ``d`` in a seeded random
        direction: p[idx] += d * scale * u, ||u|| = 1, scale = max(1, ||p0[idx]||) unless the
        problem declares one. Shares the compiled functions; has its own counters."""
        other = self.copy()
        if d == 0:
            return other
        dd = self.definition
        idx = dd.disturb_idx if dd.disturb_idx is not None else np.arange(self._pfull0.size - 1)
        if len(idx) == 0:
            raise ValueError(f"{self.name} has no cost reference to disturb")
        p0 = self._pfull0[idx]
        scale = dd.disturb_scale if dd.disturb_scale is not None else max(1.0, np.linalg.norm(p0))
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xD157]))
        u = rng.standard_normal(len(idx))
        u /= np.linalg.norm(u)
        other.p[idx] = p0 + d * scale * u
        return other

    def with_eps(self, eps: float) -> NLP:
        """A copy with another relaxation parameter (homotopies); shares compiled functions."""
        other = self.copy()
        other.p[-1] = eps
        other.eps_comp = float(eps)
        return other

    def copy(self) -> NLP:
        """Shallow copy sharing compiled evaluators, with its own p and fresh counters."""
        other = object.__new__(NLP)
        other.__dict__.update(self.__dict__)
        other.p = self.p.copy()
        other.counters = Counters()
        return other

    # ---------------------------------------------------------------- helpers for adapters
    def bound_masks(self) -> dict[str, np.ndarray]:
        """Row masks of g: equality, lower-only, upper-only, range (NLPModels' jfix, ...)."""
        fl, fu = np.isfinite(self.lbg), np.isfinite(self.ubg)
        eq = self.lbg == self.ubg
        return {"eq": eq, "low": fl & ~fu, "upp": fu & ~fl, "rng": fl & fu & ~eq,
                "free": ~fl & ~fu}


def _sym_from_lower(v: np.ndarray, r: np.ndarray, c: np.ndarray, n: int,
                    lower: bool) -> sp.csr_matrix:
    L = sp.csr_matrix((v, (r, c)), shape=(n, n))
    if lower:
        return L
    off = r != c
    U = sp.csr_matrix((v[off], (c[off], r[off])), shape=(n, n))
    return (L + U).tocsr()


def _formulation_rows(form_name: str, G: Any, H: Any, eps: Any) -> list[tuple[Any, float, float]]:
    """The rows transcribing the pairs ``(G, H)`` by a formulation: blocks of len(G) rows, each
    with its bounds, in the order they take in g."""
    prod = G * H
    if form_name == "product-eq":
        return [(prod, 0.0, 0.0)]
    if form_name == "product-ineq":
        return [(prod, -INF, 0.0)]
    if form_name == "scholtes":
        return [(prod - eps, -INF, 0.0)]
    if form_name == "lin-fukushima":
        return [(prod - eps**2, -INF, 0.0),
                ((G + eps) * (H + eps) - eps**2, 0.0, INF)]
    if form_name == "fischer-burmeister":
        # smoothed FB: phi = G + H - sqrt(G^2 + H^2 + 2 eps^2); phi=0 <=> G,H>=0, GH=eps^2.
        # A floor of 1e-16 under the square root keeps the derivative finite at G=H=0.
        return [(G + H - ca.sqrt(G**2 + H**2 + 2 * eps**2 + 1e-16), 0.0, 0.0)]
    raise ValueError(f"unknown formulation {form_name!r}")


def _symbol_index(x: Any) -> dict[int, int] | None:
    """{element hash of x[j]: j} for an SX x of plain symbols (a lookup that costs nothing
    against a Jacobian per pair side, 3 ms each at n = 9602), else None."""
    if not isinstance(x, ca.SX) or not x.is_valid_input():
        return None
    return {e.element_hash(): j for j, e in enumerate(ca.vertsplit(x))}


def _plain_variable_index(expr: Any, x: Any, index_of: dict[int, int] | None = None
                          ) -> int | None:
    """Index j if ``expr`` is exactly the decision variable x[j] (then G>=0 becomes a bound)."""
    if not (isinstance(expr, ca.SX) and expr.is_symbolic()):
        return None
    if index_of is not None:
        return index_of.get(expr.element_hash())
    cols = ca.jacobian(expr, x).sparsity().get_col()
    return int(cols[0]) if len(cols) == 1 else None


def compile_nlp(definition: ProblemDef, formulation: str = "product-eq") -> NLP:
    """Transcribe and compile a problem definition (see :class:`NLP`)."""
    return NLP(definition, formulation)


def finite_difference_check(nlp: NLP, x: np.ndarray, lam_g: np.ndarray | None = None,
                            h: float = 1e-6, rng_seed: int = 0) -> dict[str, float]:
    """Relative errors of grad, jac and hess_lag against central differences along random
    directions (one directional test each, plus the full gradient). Used by every problem test."""
    rng = np.random.default_rng(rng_seed)
    lam = rng.standard_normal(nlp.m) if lam_g is None else lam_g
    v = rng.standard_normal(nlp.n)
    errs = {}
    gr = nlp.grad_raw(x)
    fd = np.array([(nlp.f_raw(x + h * e) - nlp.f_raw(x - h * e)) / (2 * h)
                   for e in np.eye(nlp.n)])
    errs["grad"] = float(np.max(np.abs(gr - fd)) / max(1.0, np.max(np.abs(gr))))
    if nlp.m:
        J = nlp.jac_raw(x)
        fdj = (nlp.g_raw(x + h * v) - nlp.g_raw(x - h * v)) / (2 * h)
        jv = J @ v
        errs["jac"] = float(np.max(np.abs(jv - fdj)) / max(1.0, np.max(np.abs(jv))))
    else:
        errs["jac"] = 0.0

    def grad_lag(z: np.ndarray) -> np.ndarray:
        out = nlp.grad_raw(z)
        if nlp.m:
            out = out + nlp.jac_raw(z).T @ lam
        return out

    Hv = nlp.hess_lag_raw(x, lam) @ v
    fdh = (grad_lag(x + h * v) - grad_lag(x - h * v)) / (2 * h)
    errs["hess"] = float(np.max(np.abs(Hv - fdh)) / max(1.0, np.max(np.abs(Hv))))
    return errs


Builder = Callable[..., ProblemDef]
