"""Direct collocation of a second-order optimal-control problem into a :class:`ProblemDef`.

The study's transcription (its chapter 4), which knows nothing of robots::

    min  ∫_0^T L(q, q̇, u, t) dt + φ(q(T), q̇(T)) + Σ_points P(q, q̇, u, w, t)
    s.t. q̈ = F(q, q̇, u)                      (or the kinematic model q̈ = u)
         path constraints  lb <= c(q, q̇, u, w, t) <= ub
         complementarity   0 <= G(q, q̇, u, w, t) ⟂ H(q, q̇, u, w, t) >= 0
         q(0) = q0, q̇(0) = v0, terminal constraints lb <= ψ(q(T), q̇(T)) <= ub,
         boundary constraints lb <= β(q(0), q̇(0), q(T), q̇(T)) <= ub (periodicity)

Discretisation (N uniform intervals of length h = T/N):

- **state**: per interval k and coordinate j, a cubic in standard form shifted to the interval
  start, ``q_j(t) = a + b τ + c τ² + d τ³`` with ``τ = t - t_k`` (so ``a = q(t_k)``,
  ``b = q̇(t_k)``). ``poly="lagrange"`` (values at the equidistant nodes τ/h = 0, 1/3, 2/3, 1)
  and ``poly="chebyshev"`` (Chebyshev-Lobatto nodes τ/h = 0, 1/4, 3/4, 1) are the alternative
  parametrisation the study compared: the same cubic space in a Lagrange basis, so only the
  conditioning and the sparsity of the rows change, not the discrete optimum.
- **control**: piecewise constant, two values per interval, switching at the mid-point.
- **dynamics**: imposed at the two Gauss-Legendre points ``τ = h (1/2 ∓ √3/6)``, one in each
  control half, so each control value enters exactly one collocation equation per coordinate.
- **continuity**: position and velocity are continuous across intervals (rows).
- **initial conditions**: ``fix_initial="bounds"`` (default) fixes ``q(0)`` and ``q̇(0)`` by equal
  bounds ``lbx == ubx`` on the variables that *are* those values (a_0, b_0 in the standard basis)
  and falls back to equality rows for values that are combinations of variables (q̇(0) in a
  Lagrange basis); ``fix_initial="rows"`` always uses rows. Bounds keep m small and every
  solver handles fixed variables; rows keep every variable free for solvers that dislike
  ``lbx == ubx``.
- **points**: path constraints, complementarity pairs and the per-point decision variables w
  (e.g. contact forces) live at the collocation points and, with ``at_grid=True``, also at the
  grid points t_0..t_N (where u is the value of the half that starts there, the last half at
  t_N). Events (:class:`EventConstraint`, :class:`PointVarBound`) pin a point by its time.
- **costs**: the running cost is integrated by Gauss-Legendre quadrature on each control half
  (``quad_points`` nodes, default 4: exact for polynomial integrands up to degree 7, e.g. u²
  plus ‖q‖² of a cubic, which is degree 6), so polynomial costs are integrated exactly.

The Jacobian is sparse and banded: the variables and rows are ordered interval by interval.
Everything a plot needs to rebuild q(t), q̇(t), u(t) and w at the points from a solution vector
is stored, as plain lists, in ``ProblemDef.info["collocation"]`` (see :class:`Layout`), so that a
report can draw from a stored ``x`` without CasADi or a solver.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef, as_vector

POLYS = ("standard", "lagrange", "chebyshev")
"""State parametrisations: standard shifted monomials, Lagrange at equidistant nodes, Lagrange at
Chebyshev-Lobatto nodes."""

#: collocation points as fractions of the interval: the two Gauss-Legendre points
COLLOCATION_S = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)

_NODES = {
    "lagrange": (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0),
    "chebyshev": (0.0, 0.25, 0.75, 1.0),  # (1 - cos(k π / 3)) / 2
}

Vec = Any  # a CasADi SX column (symbolic) -- the callables below receive and return these
PointFn = Callable[[Vec, Vec, Vec, Vec, float], Vec]
"""``fn(q, qd, u, w, t) -> SX column``, evaluated symbolically at each point."""


# --------------------------------------------------------------------------------------------
# problem description
# --------------------------------------------------------------------------------------------
@dataclass
class PathConstraint:
    """``lb <= fn(q, qd, u, w, t) <= ub`` at the points selected by ``where``:
    ``"points"`` (every point: collocation points, and grid points when ``at_grid``),
    ``"collocation"`` or ``"grid"`` (grid points t_0..t_N; without ``at_grid`` there are no
    point variables there and fn receives an empty w)."""

    fn: PointFn
    lb: Any
    ub: Any
    name: str = ""
    where: str = "points"


@dataclass
class Complementarity:
    """``0 <= G(q, qd, u, w, t) ⟂ H(q, qd, u, w, t) >= 0`` (same lengths) at every point.

    Declared into ProblemDef.comp_G/comp_H; nlp.py transcribes them by the chosen formulation
    (when G is a plain point variable, G >= 0 becomes a bound)."""

    G: PointFn
    H: PointFn
    name: str = ""


@dataclass
class TerminalConstraint:
    """``lb <= fn(q(T), qd(T)) <= ub``."""

    fn: Callable[[Vec, Vec], Vec]
    lb: Any
    ub: Any
    name: str = ""


@dataclass
class BoundaryConstraint:
    """``lb <= fn(q(0), qd(0), q(T), qd(T)) <= ub``: conditions linking both ends, e.g. a
    periodic gait cycle q(T) = q(0) + shift, qd(T) = qd(0)."""

    fn: Callable[[Vec, Vec, Vec, Vec], Vec]
    lb: Any
    ub: Any
    name: str = ""


@dataclass
class EventConstraint:
    """``lb <= fn(q, qd, u, w) <= ub`` at the single point whose time is ``t``."""

    t: float
    fn: Callable[[Vec, Vec, Vec, Vec], Vec]
    lb: Any
    ub: Any
    name: str = ""


@dataclass
class PointVarBound:
    """Tighter bounds on the point variables w at the point whose time is ``t`` (entries that
    are NaN keep the default bounds). ``lb == ub`` prescribes a value, e.g. a contact force."""

    t: float
    lb: Any
    ub: Any


@dataclass
class OCP:
    """A continuous second-order optimal-control problem (see module docstring).

    ``dynamics(q, qd, u) -> q̈``; ``None`` is the kinematic model q̈ = u (needs nu == nq).
    The callables receive CasADi SX columns and must return SX expressions; a model that owns
    CasADi Functions (a robot's kinematics) calls them on these symbols, which inlines them.
    ``p``/``p0`` is an optional parameter symbol the callables may close over (the cost
    reference that NLP.disturb moves).
    """

    nq: int
    nu: int
    T: float
    dynamics: Callable[[Vec, Vec, Vec], Vec] | None = None
    running_cost: Callable[[Vec, Vec, Vec, float], Vec] | None = None
    terminal_cost: Callable[[Vec, Vec], Vec] | None = None
    #: summed (not integrated) over the points: for regularising point variables
    point_cost: PointFn | None = None
    path_constraints: list[PathConstraint] = field(default_factory=list)
    complementarity: list[Complementarity] = field(default_factory=list)
    terminal_constraints: list[TerminalConstraint] = field(default_factory=list)
    boundary_constraints: list[BoundaryConstraint] = field(default_factory=list)
    events: list[EventConstraint] = field(default_factory=list)
    #: per-point decision variables (contact forces, ...)
    nw: int = 0
    w_lb: Any = -INF
    w_ub: Any = INF
    w_guess: Any = 0.0
    w_bounds: list[PointVarBound] = field(default_factory=list)
    #: initial state (None: free)
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    #: terminal state equalities (None: free); shortcuts for TerminalConstraint
    qT: np.ndarray | None = None
    vT: np.ndarray | None = None
    #: state and control bounds; state bounds at ``state_bounds_at`` ("grid" or "points")
    q_lb: Any = -INF
    q_ub: Any = INF
    v_lb: Any = -INF
    v_ub: Any = INF
    state_bounds_at: str = "points"
    u_lb: Any = -INF
    u_ub: Any = INF
    #: initial guess: a posture held at rest (default q0, else 0), or a path t -> q,
    #: and a constant control
    q_guess: np.ndarray | Callable[[float], Any] | None = None
    u_guess: Any = 0.0
    p: ca.SX | None = None
    p0: np.ndarray | None = None
    q_names: Sequence[str] = ()
    u_names: Sequence[str] = ()
    w_names: Sequence[str] = ()


# --------------------------------------------------------------------------------------------
# layout: where everything sits in x (plain data, JSON-able, numpy evaluation)
# --------------------------------------------------------------------------------------------
@dataclass
class Layout:
    """Indices of the decision variables and the point set of one transcription.

    ``state_idx[k][i][j]``: x index of parameter i (coefficient i in the standard basis, node
    value i in a Lagrange basis) of coordinate j on interval k; ``coef = basis @ params``
    gives the standard coefficients (a, b, c, d). ``u_idx[k][s]``: the control of half s of
    interval k. ``w_idx[p]``: the point variables of point p, whose interval, offset τ, time,
    kind ("grid" / "collocation") and control half are ``point_*[p]``.
    """

    N: int
    T: float
    poly: str
    nq: int
    nu: int
    nw: int
    basis: list[list[float]]
    state_idx: list[list[list[int]]]
    u_idx: list[list[list[int]]]
    w_idx: list[list[int]]
    point_k: list[int]
    point_tau: list[float]
    point_t: list[float]
    point_kind: list[str]
    point_half: list[int]
    at_grid: bool
    q_names: list[str] = field(default_factory=list)
    u_names: list[str] = field(default_factory=list)
    w_names: list[str] = field(default_factory=list)

    @property
    def h(self) -> float:
        return self.T / self.N

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Layout:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    def point_index(self, t: float) -> int:
        """The point whose time is ``t`` (within 1e-9 T); ValueError if there is none."""
        tt = np.asarray(self.point_t)
        p = int(np.argmin(np.abs(tt - t)))
        if abs(tt[p] - t) > 1e-9 * max(1.0, self.T):
            kinds = "collocation and grid" if self.at_grid else "collocation"
            raise ValueError(f"no point at t={t:g} (the {kinds} points are "
                             f"{', '.join(f'{v:.4g}' for v in tt[:6])}, ...); "
                             "use at_grid=True for events at grid points")
        return p

    # ---------------------------------------------------------------- numpy evaluation
    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """Standard coefficients, shape (N, 4, nq): [k, i, j] = coefficient i of q_j on k."""
        x = np.asarray(x, float).reshape(-1)
        z = x[np.asarray(self.state_idx, dtype=np.int64)]  # (N, 4, nq)
        return np.einsum("il,klj->kij", np.asarray(self.basis), z)

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, float).reshape(-1), 0.0, self.T)
        # the 1e-9 keeps t = k h (computed with rounding) on interval k, where u starts
        k = np.minimum(np.floor(t / self.h + 1e-9).astype(np.int64), self.N - 1)
        return k, t - k * self.h

    def state(self, x: np.ndarray, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at times t, each of shape (len(t), nq)."""
        C = self.coefficients(x)
        k, tau = self._locate(t)
        ck = C[k]  # (M, 4, nq)
        one, z = np.ones_like(tau), np.zeros_like(tau)
        e0 = np.stack([one, tau, tau**2, tau**3], axis=1)
        e1 = np.stack([z, one, 2 * tau, 3 * tau**2], axis=1)
        e2 = np.stack([z, z, 2 * one, 6 * tau], axis=1)
        return tuple(np.einsum("mi,mij->mj", e, ck) for e in (e0, e1, e2))  # type: ignore

    def control(self, x: np.ndarray, t: Any) -> np.ndarray:
        """u at times t (right-continuous; the last half at t = T), shape (len(t), nu)."""
        x = np.asarray(x, float).reshape(-1)
        k, tau = self._locate(t)
        half = (tau >= 0.5 * self.h - 1e-12 * self.h).astype(np.int64)
        U = x[np.asarray(self.u_idx, dtype=np.int64)]  # (N, 2, nu)
        return U[k, half]

    def points(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """t, kind, q, qd, u and w at every point (w has shape (P, nw))."""
        x = np.asarray(x, float).reshape(-1)
        t = np.asarray(self.point_t)
        q, qd, _ = self.state(x, t)
        U = x[np.asarray(self.u_idx, dtype=np.int64)]
        u = U[np.asarray(self.point_k), np.asarray(self.point_half)]
        w = x[np.asarray(self.w_idx, dtype=np.int64)] if self.nw else np.zeros((t.size, 0))
        return {"t": t, "kind": np.asarray(self.point_kind), "q": q, "qd": qd, "u": u,
                "w": w.reshape(t.size, self.nw)}


def basis_matrix(poly: str, h: float) -> np.ndarray:
    """B with (a, b, c, d) = B @ params: identity for the standard basis, the inverse
    Vandermonde of the nodes for a Lagrange basis."""
    if poly == "standard":
        return np.eye(4)
    if poly not in _NODES:
        raise ValueError(f"unknown polynomial basis {poly!r}; known: {', '.join(POLYS)}")
    tau = np.asarray(_NODES[poly]) * h
    V = np.vander(tau, 4, increasing=True)
    return np.linalg.inv(V)


# --------------------------------------------------------------------------------------------
# transcription
# --------------------------------------------------------------------------------------------
def _col(e: Any) -> ca.SX:
    e = ca.SX(e)
    return ca.reshape(e, e.numel(), 1)


class _Rows:
    """Accumulates constraint rows with their bounds, and complementarity pairs."""

    def __init__(self) -> None:
        self.g: list[ca.SX] = []
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.G: list[ca.SX] = []
        self.H: list[ca.SX] = []

    def add(self, expr: Any, lb: Any, ub: Any, name: str = "") -> None:
        e = _col(expr)
        n = e.numel()
        if n == 0:
            return
        lo = as_vector(lb, n, f"lb of {name or 'row'}")
        hi = as_vector(ub, n, f"ub of {name or 'row'}")
        keep = np.isfinite(lo) | np.isfinite(hi)
        if not keep.all():
            idx = np.flatnonzero(keep)
            if idx.size == 0:
                return
            e = ca.vertcat(*[e[int(i)] for i in idx])
            lo, hi = lo[idx], hi[idx]
        self.g.append(e)
        self.lb.append(lo)
        self.ub.append(hi)

    def pair(self, G: Any, H: Any, name: str = "") -> None:
        G, H = _col(G), _col(H)
        if G.numel() != H.numel():
            raise ValueError(f"complementarity {name!r}: G and H lengths differ")
        self.G.append(G)
        self.H.append(H)


def transcribe(ocp: OCP, N: int, poly: str = "standard", *, at_grid: bool = False,
               quad_points: int = 4, fix_initial: str = "bounds", name: str = "ocp",
               family: str = "traj") -> ProblemDef:
    """The study's collocation NLP of ``ocp`` on N uniform intervals (see module docstring).

    Returns a ProblemDef whose ``info["collocation"]`` is the :class:`Layout` as a dict and
    whose ``var_blocks`` name the coefficient, control and point-variable blocks.
    """
    if N < 1:
        raise ValueError("N must be >= 1")
    if fix_initial not in ("bounds", "rows"):
        raise ValueError("fix_initial must be 'bounds' or 'rows'")
    if ocp.state_bounds_at not in ("grid", "points"):
        raise ValueError("state_bounds_at must be 'grid' or 'points'")
    nq, nu, nw, T = ocp.nq, ocp.nu, ocp.nw, float(ocp.T)
    if ocp.dynamics is None and nu != nq:
        raise ValueError("the kinematic model q̈ = u needs nu == nq")
    h = T / N
    B = basis_matrix(poly, h)
    Bdm = ca.DM(B)

    # ---- variables, interval by interval: params (4 x nq), u (2 x nu), w at its points
    state_idx = np.zeros((N, 4, nq), dtype=np.int64)
    u_idx = np.zeros((N, 2, nu), dtype=np.int64)
    pts: list[tuple[int, float, str, int]] = []  # (k, tau, kind, half)
    w_idx: list[np.ndarray] = []
    n = 0
    for k in range(N):
        state_idx[k] = np.arange(n, n + 4 * nq).reshape(4, nq)
        n += 4 * nq
        u_idx[k] = np.arange(n, n + 2 * nu).reshape(2, nu)
        n += 2 * nu
        local = ([(k, 0.0, "grid", 0)] if at_grid else []) + [
            (k, COLLOCATION_S[0] * h, "collocation", 0),
            (k, COLLOCATION_S[1] * h, "collocation", 1)]
        for pt in local:
            pts.append(pt)
            w_idx.append(np.arange(n, n + nw))
            n += nw
    if at_grid:
        pts.append((N - 1, h, "grid", 1))
        w_idx.append(np.arange(n, n + nw))
        n += nw
    x = ca.SX.sym("x", n)
    lbx, ubx = np.full(n, -INF), np.full(n, INF)
    x0 = np.zeros(n)

    def tighten(j: int, lo: float, hi: float) -> None:
        lbx[j] = max(lbx[j], lo)
        ubx[j] = min(ubx[j], hi)

    Z = [ca.reshape(x[state_idx[k].reshape(-1).tolist()], nq, 4).T for k in range(N)]
    # (4 x nq) params -> standard coefficients; the standard basis skips the product
    C = Z if poly == "standard" else [ca.mtimes(Bdm, Zk) for Zk in Z]
    U = [[x[u_idx[k, s].tolist()] for s in range(2)] for k in range(N)]
    W = [x[w.tolist()] if nw else ca.SX(0, 1) for w in w_idx]

    def e_row(tau: float, der: int) -> np.ndarray:
        if der == 0:
            return np.array([1.0, tau, tau**2, tau**3])
        if der == 1:
            return np.array([0.0, 1.0, 2 * tau, 3 * tau**2])
        return np.array([0.0, 0.0, 2.0, 6 * tau])

    def ev(k: int, tau: float, der: int) -> ca.SX:
        return ca.mtimes(C[k].T, ca.DM(e_row(tau, der)))

    def value_or_row(rows: _Rows, k: int, tau: float, der: int, lo: np.ndarray,
                     hi: np.ndarray, allow_bound: bool, name: str) -> None:
        """lo <= q^(der)(t_k + tau) <= hi per coordinate, as bounds where that value is a
        single variable of the basis, else as rows."""
        ell = e_row(tau, der) @ B  # functional on the params of one coordinate
        nz = np.flatnonzero(np.abs(ell) > 1e-12 * np.max(np.abs(ell)))
        unit = allow_bound and nz.size == 1 and abs(ell[nz[0]] - 1.0) < 1e-12
        expr = ev(k, tau, der)
        for j in range(nq):
            if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
                continue
            if unit:
                tighten(int(state_idx[k, nz[0], j]), lo[j], hi[j])
            else:
                rows.add(expr[j], lo[j], hi[j], name)

    rows = _Rows()
    q_lb, q_ub = as_vector(ocp.q_lb, nq, "q_lb"), as_vector(ocp.q_ub, nq, "q_ub")
    v_lb, v_ub = as_vector(ocp.v_lb, nq, "v_lb"), as_vector(ocp.v_ub, nq, "v_ub")
    u_lb, u_ub = as_vector(ocp.u_lb, nu, "u_lb"), as_vector(ocp.u_ub, nu, "u_ub")
    w_lb, w_ub = as_vector(ocp.w_lb, nw, "w_lb"), as_vector(ocp.w_ub, nw, "w_ub")

    # ---- initial conditions
    bound_init = fix_initial == "bounds"
    if ocp.q0 is not None:
        q0 = as_vector(ocp.q0, nq, "q0")
        value_or_row(rows, 0, 0.0, 0, q0, q0, bound_init, "q0")
    if ocp.v0 is not None:
        v0 = as_vector(ocp.v0, nq, "v0")
        value_or_row(rows, 0, 0.0, 1, v0, v0, bound_init, "v0")

    point_t = [k * h + tau for k, tau, _, _ in pts]
    layout = Layout(N=N, T=T, poly=poly, nq=nq, nu=nu, nw=nw, basis=B.tolist(),
                    state_idx=state_idx.tolist(), u_idx=u_idx.tolist(),
                    w_idx=[w.tolist() for w in w_idx], point_k=[p[0] for p in pts],
                    point_tau=[p[1] for p in pts], point_t=point_t,
                    point_kind=[p[2] for p in pts], point_half=[p[3] for p in pts],
                    at_grid=at_grid, q_names=list(ocp.q_names), u_names=list(ocp.u_names),
                    w_names=list(ocp.w_names))

    # ---- quadrature on a half interval [0, h/2] (shifted to each half)
    gx, gw = np.polynomial.legendre.leggauss(int(quad_points))
    qs = 0.25 * h * (gx + 1.0)  # nodes in [0, h/2]
    qw = 0.25 * h * gw
    f: Any = ca.SX(0)

    pts_of: dict[int, list[int]] = {}
    for p, (k, _, _, _) in enumerate(pts):
        pts_of.setdefault(k, []).append(p)

    for k in range(N):
        t_k = k * h
        # dynamics at the two collocation points, one per control half
        for s, frac in enumerate(COLLOCATION_S):
            tau = frac * h
            qk, vk, ak = ev(k, tau, 0), ev(k, tau, 1), ev(k, tau, 2)
            rhs = U[k][s] if ocp.dynamics is None else _col(ocp.dynamics(qk, vk, U[k][s]))
            rows.add(ak - rhs, 0.0, 0.0, "dynamics")
        # continuity of position and velocity into the next interval
        if k + 1 < N:
            rows.add(ev(k, h, 0) - ev(k + 1, 0.0, 0), 0.0, 0.0, "continuity q")
            rows.add(ev(k, h, 1) - ev(k + 1, 0.0, 1), 0.0, 0.0, "continuity qd")
        # control bounds
        for s in range(2):
            for j in range(nu):
                tighten(int(u_idx[k, s, j]), u_lb[j], u_ub[j])
        # running cost
        if ocp.running_cost is not None:
            for s in range(2):
                for tq, wq in zip(qs + 0.5 * s * h, qw, strict=True):
                    L = ocp.running_cost(ev(k, tq, 0), ev(k, tq, 1), U[k][s], t_k + tq)
                    f = f + wq * L
        # per-point: variable bounds, state bounds, path constraints, pairs, point cost
        for p in pts_of.get(k, []):  # the final grid point belongs to interval N-1
            _, tau, kind, s = pts[p]
            for j in range(nw):
                tighten(int(w_idx[p][j]), w_lb[j], w_ub[j])
            if ocp.state_bounds_at == "points" or kind == "grid":
                value_or_row(rows, k, tau, 0, q_lb, q_ub, True, "q bounds")
                value_or_row(rows, k, tau, 1, v_lb, v_ub, True, "qd bounds")
            qp, vp, up, wp, tp = ev(k, tau, 0), ev(k, tau, 1), U[k][s], W[p], point_t[p]
            for pc in ocp.path_constraints:
                if pc.where == "points" or pc.where == kind:
                    out = _col(pc.fn(qp, vp, up, wp, tp))
                    rows.add(out, as_vector(pc.lb, out.numel(), pc.name),
                             as_vector(pc.ub, out.numel(), pc.name), pc.name)
            for cp in ocp.complementarity:
                rows.pair(cp.G(qp, vp, up, wp, tp), cp.H(qp, vp, up, wp, tp), cp.name)
            if ocp.point_cost is not None:
                f = f + ocp.point_cost(qp, vp, up, wp, tp)

    # state bounds at the grid points when no point sits there
    if not at_grid and ocp.state_bounds_at == "grid":
        for k in range(N):
            value_or_row(rows, k, 0.0, 0, q_lb, q_ub, True, "q bounds")
            value_or_row(rows, k, 0.0, 1, v_lb, v_ub, True, "qd bounds")
        value_or_row(rows, N - 1, h, 0, q_lb, q_ub, True, "q bounds")
        value_or_row(rows, N - 1, h, 1, v_lb, v_ub, True, "qd bounds")
    # path constraints at the grid points when no point sits there (no w: there is none)
    grid_pcs = [pc for pc in ocp.path_constraints if pc.where == "grid"]
    if not at_grid and grid_pcs:
        for k, tau, s in [(k, 0.0, 0) for k in range(N)] + [(N - 1, h, 1)]:
            qg, vg = ev(k, tau, 0), ev(k, tau, 1)
            for pc in grid_pcs:
                out = _col(pc.fn(qg, vg, U[k][s], ca.SX(0, 1), k * h + tau))
                rows.add(out, as_vector(pc.lb, out.numel(), pc.name),
                         as_vector(pc.ub, out.numel(), pc.name), pc.name)

    # ---- terminal conditions and cost
    qT_, vT_ = ev(N - 1, h, 0), ev(N - 1, h, 1)
    if ocp.qT is not None:
        qT = as_vector(ocp.qT, nq, "qT")
        rows.add(qT_ - ca.DM(qT), 0.0, 0.0, "qT")
    if ocp.vT is not None:
        vT = as_vector(ocp.vT, nq, "vT")
        rows.add(vT_ - ca.DM(vT), 0.0, 0.0, "vT")
    for tc in ocp.terminal_constraints:
        out = _col(tc.fn(qT_, vT_))
        n_out = out.numel()
        rows.add(out, as_vector(tc.lb, n_out, tc.name), as_vector(tc.ub, n_out, tc.name),
                 tc.name)
    q0_, v0_ = ev(0, 0.0, 0), ev(0, 0.0, 1)
    for bc in ocp.boundary_constraints:
        out = _col(bc.fn(q0_, v0_, qT_, vT_))
        n_out = out.numel()
        rows.add(out, as_vector(bc.lb, n_out, bc.name), as_vector(bc.ub, n_out, bc.name),
                 bc.name)
    if ocp.terminal_cost is not None:
        f = f + ocp.terminal_cost(qT_, vT_)

    # ---- events at a given time
    for evc in ocp.events:
        p = layout.point_index(evc.t)
        k, tau, _, s = pts[p]
        out = _col(evc.fn(ev(k, tau, 0), ev(k, tau, 1), U[k][s], W[p]))
        n_out = out.numel()
        rows.add(out, as_vector(evc.lb, n_out, evc.name), as_vector(evc.ub, n_out, evc.name),
                 evc.name)
    for pb in ocp.w_bounds:
        p = layout.point_index(pb.t)
        lo, hi = as_vector(pb.lb, nw, "PointVarBound.lb"), as_vector(pb.ub, nw, "PointVarBound.ub")
        for j in range(nw):
            tighten(int(w_idx[p][j]), -INF if np.isnan(lo[j]) else lo[j],
                    INF if np.isnan(hi[j]) else hi[j])

    # ---- initial guess: the posture held at rest, constant control, default point values
    qg = ocp.q_guess if ocp.q_guess is not None else (ocp.q0 if ocp.q0 is not None else 0.0)
    ug, wg = as_vector(ocp.u_guess, nu, "u_guess"), as_vector(ocp.w_guess, nw, "w_guess")
    Vh = np.vander(np.asarray(_NODES["lagrange"]) * h, 4, increasing=True)
    for k in range(N):
        if callable(qg):  # interpolate the guessed path at 4 nodes (exact for cubics)
            vals = np.array([as_vector(qg(k * h + s * h), nq, "q_guess")
                             for s in _NODES["lagrange"]])
            coef = np.linalg.solve(Vh, vals)
        else:
            coef = np.zeros((4, nq))
            coef[0] = as_vector(qg, nq, "q_guess")
        x0[state_idx[k]] = np.linalg.solve(B, coef)  # params with B @ params = coef
        x0[u_idx[k]] = ug
    for w in w_idx:
        x0[w] = wg
    x0 = np.clip(x0, lbx, ubx)  # fixed variables (q0, prescribed forces) at their values

    g = ca.vertcat(*rows.g) if rows.g else ca.SX(0, 1)
    lbg = np.concatenate(rows.lb) if rows.lb else np.zeros(0)
    ubg = np.concatenate(rows.ub) if rows.ub else np.zeros(0)
    comp_G = ca.vertcat(*rows.G) if rows.G else None
    comp_H = ca.vertcat(*rows.H) if rows.H else None

    blocks: dict[str, np.ndarray] = {"u": u_idx.reshape(-1)}
    if poly == "standard":
        for i, c in enumerate("abcd"):
            blocks[c] = state_idx[:, i, :].reshape(-1)
    else:
        blocks["nodes"] = state_idx.reshape(-1)
    if nw:
        blocks["w"] = np.concatenate(w_idx)
    return ProblemDef(
        name=name, family=family, x=x, f=f, g=g, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx, x0=x0,
        p=ocp.p, p0=None if ocp.p0 is None else np.asarray(ocp.p0, float),
        comp_G=comp_G, comp_H=comp_H, var_blocks=blocks,
        info={"collocation": layout.to_dict()})


def layout_of(definition_or_info: ProblemDef | dict[str, Any]) -> Layout:
    """The :class:`Layout` stored by :func:`transcribe` (from a ProblemDef or its info)."""
    info = definition_or_info.info if isinstance(definition_or_info, ProblemDef) \
        else definition_or_info
    return Layout.from_dict(info["collocation"])


__all__ = ["COLLOCATION_S", "OCP", "POLYS", "BoundaryConstraint", "Complementarity",
           "EventConstraint", "Layout",
           "PathConstraint", "PointVarBound", "TerminalConstraint", "basis_matrix",
           "layout_of", "transcribe"]
