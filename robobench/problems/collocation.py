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

Modules, one job each: this one describes the problem (:class:`OCP` and its constraints) and
chooses the construction; :mod:`.collocation_layout` lays out the variables and holds the plain
data; :mod:`.collocation_blocks` builds one interval's expressions once and maps them over the
horizon (the default: the NLP differentiates one interval, not the whole graph);
:mod:`.collocation_pointwise` builds every point on the global symbols (the reference, and the
fallback for models whose callables need a numeric time).
"""


from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef
from robobench.problems.collocation_layout import (
    COLLOCATION_S,
    MONOMIAL,
    NODES,
    POLYS,
    Layout,
    basis_matrix,
)

_NODES = NODES  # the name this module had before the split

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



CONSTRUCTIONS = ("blocks", "pointwise")
"""How :func:`transcribe` builds the NLP: mapped interval elements (default) or point by point
on the global symbols (the same transcription; the reference and the fallback)."""


def transcribe(ocp: OCP, N: int, poly: str = "standard", *, at_grid: bool = False,
               quad_points: int = 4, fix_initial: str = "bounds", name: str = "ocp",
               family: str = "traj", construction: str = "blocks") -> ProblemDef:
    """The study's collocation NLP of ``ocp`` on N uniform intervals (see module docstring).

    Returns a ProblemDef whose ``info["collocation"]`` is the :class:`Layout` as a dict, whose
    ``var_blocks`` name the coefficient, control and point-variable blocks and, with the
    default ``construction="blocks"``, whose ``elements`` let the NLP differentiate one
    interval instead of the whole problem (a model whose callables cannot take a symbolic
    time is built point by point instead, with the same result).
    """
    if N < 1:
        raise ValueError("N must be >= 1")
    if fix_initial not in ("bounds", "rows"):
        raise ValueError("fix_initial must be 'bounds' or 'rows'")
    if ocp.state_bounds_at not in ("grid", "points"):
        raise ValueError("state_bounds_at must be 'grid' or 'points'")
    if ocp.dynamics is None and ocp.nu != ocp.nq:
        raise ValueError("the kinematic model q̈ = u needs nu == nq")
    if construction not in CONSTRUCTIONS:
        raise ValueError(f"construction must be one of {', '.join(CONSTRUCTIONS)}")
    basis_matrix(poly, 1.0)  # an unknown basis is a ValueError before any construction
    kw = {"at_grid": at_grid, "quad_points": quad_points, "fix_initial": fix_initial,
          "name": name, "family": family}
    d = None
    if construction == "blocks":
        from robobench.problems.collocation_blocks import transcribe_blocks

        d = transcribe_blocks(ocp, N, poly, **kw)
    if d is None:
        from robobench.problems.collocation_pointwise import transcribe_pointwise

        d = transcribe_pointwise(ocp, N, poly, **kw)
    return d


def layout_of(definition_or_info: ProblemDef | dict[str, Any]) -> Layout:
    """The :class:`Layout` stored by :func:`transcribe` (from a ProblemDef or its info)."""
    info = definition_or_info.info if isinstance(definition_or_info, ProblemDef) \
        else definition_or_info
    return Layout.from_dict(info["collocation"])


__all__ = ["COLLOCATION_S", "CONSTRUCTIONS", "MONOMIAL", "OCP", "POLYS", "BoundaryConstraint",
           "Complementarity", "EventConstraint", "Layout", "PathConstraint", "PointVarBound",
           "TerminalConstraint", "basis_matrix", "layout_of", "transcribe"]
