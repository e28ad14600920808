"""Classic MPCC test problems (family ``mpcc``, ids ``mpcc-<name>``), after MacMPEC.

MacMPEC (S. Leyffer, "MacMPEC: AMPL collection of MPECs", Argonne/Dundee, 2000-2015) is the
standard set of small mathematical programs with complementarity constraints. Every problem here
is written from its published statement (the AMPL ``.mod`` file and the paper it cites) as CasADi
expressions, with

- the ``.mod`` file's start point as ``x0`` (AMPL starts unset variables at 0),
- the best known objective of the MacMPEC table as ``f_best``, with two documented exceptions:
  ``scholtes4`` has the exact optimum 0 instead of the table's numerical -3.07e-7, and
  ``ex9.1.2`` has -16, the optimum once its binary variable is relaxed to a continuous one
  (MacMPEC's -6.25 needs y binary, which no NLP can express),
- a box for random starts (``start_lb``/``start_ub``) that contains the solution and the
  interesting part of the feasible set,
- ``info["solution"]``: a point attaining ``f_best`` (checked by tests/test_mpcc.py), found by
  hand or by enumerating the complementarity branches (every LPCC here is small enough).

Complementarity conversion. AMPL's ``0 <= G complements H >= 0`` becomes one declared pair
(``comp_G = G``, ``comp_H = H``); the bounds G >= 0, H >= 0 are then imposed by the NLP's
transcription (as variable bounds when a side is a plain variable). A MacMPEC pair
``expr <= 0 complements w >= 0`` is written ``G = -expr``.

Sizes follow AMPL after presolve: a variable that appears nowhere (``x[3]`` of ex9.1.3) is
dropped, which is why ``ex9.1.10`` (= ``ex9.1.8`` plus an unused ``y3``) is not included.
``dempe`` is included although its infimum 28.25 is not attained (the multiplier ``w`` runs to
infinity; Luo, Pang & Ralph 1996, p. 354): it is a known trap, marked
``info["attained"] = False``, tagged ``unattained-infimum`` (its f_best 28.25 is an infimum)
and without a solution.

:func:`contact_mode` summarises which side of each pair is active at a point; the store keeps
it as a metric and the contact problems (contact.py) read it as "which feet are on the ground".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, NLP, ProblemDef
from robobench.problems.registry import register_problem

#: the report reads these as the classic MPCC test set (claim C6 groups problems by tag)
TEST_SET = ("mpcc-test-set",)
#: the tag of a best known value that no feasible point attains (report/success.py judges
#: such runs by feasibility and closeness to the infimum, not by `solved`)
UNATTAINED = "unattained-infimum"


# --------------------------------------------------------------------------------------------
# contact modes
# --------------------------------------------------------------------------------------------
def contact_mode(nlp: NLP, x: np.ndarray, tol: float = 1e-6) -> str:
    """One character per declared pair ``0 <= G_k ⟂ H_k >= 0`` at ``x``.

    - ``'G'``: only G_k is zero (|G_k| <= tol < H_k); for a contact pair G = normal force, so the
      foot is in the air, carrying nothing;
    - ``'H'``: only H_k is zero; for a contact pair H = height, so the foot is on the ground;
    - ``'B'``: both are zero (biactive, degenerate: on the ground and carrying nothing);
    - ``'-'``: neither is within tol: complementarity is violated at this point.

    The string (e.g. ``'GHHH'``) is a compact, comparable label of the branch a solver ended on:
    the store groups runs by it, and two runs that reach the same f on different branches are
    told apart. Empty for problems without pairs.
    """
    if nlp.meta.n_comp == 0:
        return ""
    G, H = nlp.comp_values(np.asarray(x, float))
    out = []
    for g, h in zip(G, H, strict=True):
        zg, zh = abs(g) <= tol, abs(h) <= tol
        out.append("B" if zg and zh else "G" if zg else "H" if zh else "-")
    return "".join(out)


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
class _Vars:
    """Named variable blocks stacked into one column ``x`` (order of declaration)."""

    def __init__(self, **sizes: int):
        self.blocks: dict[str, np.ndarray] = {}
        parts = []
        k = 0
        for name, size in sizes.items():
            parts.append(ca.SX.sym(name, size))
            self.blocks[name] = np.arange(k, k + size)
            k += size
        self.x = ca.vertcat(*parts)
        self.n = k
        self._parts = dict(zip(sizes, parts, strict=True))

    def __getitem__(self, name: str) -> ca.SX:
        return self._parts[name]

    def vec(self, default: float, **values: Sequence[float] | float) -> np.ndarray:
        """A numeric vector in the layout of ``x``, ``default`` where a block is not given."""
        v = np.full(self.n, float(default))
        for name, val in values.items():
            v[self.blocks[name]] = val
        return v


def _rows(*items: tuple[ca.SX, float, float]) -> tuple[ca.SX, np.ndarray, np.ndarray]:
    """(expr, lb, ub) triples -> g, lbg, ubg."""
    if not items:
        return ca.SX(0, 1), np.zeros(0), np.zeros(0)
    return (ca.vertcat(*[e for e, _, _ in items]), np.array([lo for _, lo, _ in items], float),
            np.array([hi for _, _, hi in items], float))


def _eq(expr: ca.SX, rhs: float = 0.0) -> tuple[ca.SX, float, float]:
    return expr, rhs, rhs


def _le(expr: ca.SX, rhs: float) -> tuple[ca.SX, float, float]:
    return expr, -INF, rhs


def _ge(expr: ca.SX, rhs: float) -> tuple[ca.SX, float, float]:
    return expr, rhs, INF


def _mpcc(name: str, V: _Vars, f: ca.SX, cons: Sequence[tuple[ca.SX, float, float]],
          lbx: np.ndarray, ubx: np.ndarray, x0: np.ndarray, G: Sequence[ca.SX],
          H: Sequence[ca.SX], f_best: float, start_lb: np.ndarray, start_ub: np.ndarray,
          solution: np.ndarray | None, source: str, **info: Any) -> ProblemDef:
    """Assemble a ProblemDef of this family (one place for the common fields)."""
    g, lbg, ubg = _rows(*cons)
    meta: dict[str, Any] = {"macmpec": name, "source": source, "attained": solution is not None}
    if solution is not None:
        meta["solution"] = np.asarray(solution, float)
    meta.update(info)
    return ProblemDef(name=f"mpcc-{name}", family="mpcc", x=V.x, f=f, g=g, lbg=lbg, ubg=ubg,
                      lbx=lbx, ubx=ubx, x0=x0, comp_G=ca.vertcat(*G), comp_H=ca.vertcat(*H),
                      start_lb=start_lb, start_ub=start_ub, f_best=f_best,
                      var_blocks=dict(V.blocks), info=meta)


def _box(V: _Vars, lbx: np.ndarray, width: float, free: float | None = None
         ) -> tuple[np.ndarray, np.ndarray]:
    """Start box: [lb, lb + width] for variables bounded below, [-free, free] for free ones."""
    free = width if free is None else free
    lo = np.where(np.isfinite(lbx), lbx, -free)
    hi = np.where(np.isfinite(lbx), lo + width, free)
    return lo, hi


# --------------------------------------------------------------------------------------------
# bilevel programs from Bard, Facchinei-Jiang-Qi, Dempe
# --------------------------------------------------------------------------------------------
@register_problem("mpcc-bard1", "mpcc", tags=TEST_SET)
def bard1() -> ProblemDef:
    """bard1: convex bilevel QP through its lower-level KKT conditions (3 pairs), f* = 17.

    J.F. Bard, "Convex two-level optimization", Math. Programming 40(1):15-27, 1988; MacMPEC
    ``bard1.mod``. min (x-5)^2 + (2y+1)^2, x, y >= 0, 2(y-1) - 1.5x + l1 - l2/2 + l3 = 0,
    0 <= (3x - y - 3, -x + y/2 + 4, -x - y + 7) ⟂ l >= 0. Solution (x, y, l) = (1, 0, 3.5, 0, 0).
    """
    V = _Vars(x=1, y=1, l=3)
    x, y, l = V["x"], V["y"], V["l"]
    f = (x - 5) ** 2 + (2 * y + 1) ** 2
    cons = [_eq(2 * (y - 1) - 1.5 * x + l[0] - 0.5 * l[1] + l[2])]
    G = [3 * x - y - 3, -x + 0.5 * y + 4, -x - y + 7]
    lbx = V.vec(-INF, x=0, y=0)
    lo, hi = _box(V, lbx, 10.0)
    return _mpcc("bard1", V, f, cons, lbx, V.vec(INF), V.vec(0.0), G, [l[0], l[1], l[2]], 17.0,
                 lo, hi, V.vec(0.0, x=1, l=[3.5, 0, 0]), "Bard 1988; MacMPEC bard1.mod")


@register_problem("mpcc-bard3", "mpcc", tags=TEST_SET)
def bard3() -> ProblemDef:
    """bard3: nonconvex bilevel program with a quadratic lower-level constraint, f* = -12.6787.

    J.F. Bard, "Convex two-level optimization", Math. Programming 40(1):15-27, 1988; MacMPEC
    ``bard3.mod``: min -x1^2 - 3x2 - 4y1 + y2^2 s.t. x1^2 + 2x2 <= 4, the lower-level
    stationarity 2y1 + 2l1 - 3l2 = 0, -5 - l1 + 4l2 = 0 and
    0 <= (x1^2 - 2x1 + x2^2 - 2y1 + y2 + 3, x2 + 3y1 - 4y2 - 4) ⟂ l >= 0, all variables >= 0.
    """
    V = _Vars(x=2, y=2, l=2)
    x, y, l = V["x"], V["y"], V["l"]
    f = -x[0] ** 2 - 3 * x[1] - 4 * y[0] + y[1] ** 2
    cons = [_le(x[0] ** 2 + 2 * x[1], 4.0), _eq(2 * y[0] + 2 * l[0] - 3 * l[1]),
            _eq(-5 - l[0] + 4 * l[1])]
    G = [x[0] ** 2 - 2 * x[0] + x[1] ** 2 - 2 * y[0] + y[1] + 3, x[1] + 3 * y[0] - 4 * y[1] - 4]
    lbx = V.vec(0.0)
    lo, hi = _box(V, lbx, 5.0)
    sol = _BARD3_SOLUTION
    return _mpcc("bard3", V, f, cons, lbx, V.vec(INF), V.vec(0.0), G, [l[0], l[1]], -12.6787,
                 lo, hi, sol, "Bard 1988; MacMPEC bard3.mod")


#: from enumerating both branches: x = (0, 2) (x1^2 + 2 x2 <= 4 active), second pair active
_BARD3_SOLUTION = np.array([0.0, 2.0, 1.875, 0.90625, 0.0, 1.25])


@register_problem("mpcc-dempe", "mpcc", tags=(*TEST_SET, UNATTAINED))
def dempe() -> ProblemDef:
    """dempe: bilevel program whose infimum 28.25 is not attained by the KKT reformulation.

    S. Dempe, "A necessary and sufficient optimality condition for bilevel programming problems",
    Optimization 25:341-354, 1992; Luo, Pang & Ralph, "Mathematical Programs with Equilibrium
    Constraints", CUP 1996, p. 354; MacMPEC ``dempe.mod``. min (x-3.5)^2 + (z+4)^2 s.t.
    z - 3 + 2zw = 0, 0 <= x - z^2 ⟂ w >= 0. Along the feasible branch x = z^2, z = 3/(1+2w),
    f decreases to 28.25 as w -> infinity: a solver "converging" here must let w grow.
    """
    V = _Vars(x=1, z=1, w=1)
    x, z, w = V["x"], V["z"], V["w"]
    f = (x - 3.5) ** 2 + (z + 4) ** 2
    cons = [_eq(z - 3 + 2 * z * w)]
    lbx = V.vec(-INF, w=0)
    lo, hi = _box(V, lbx, 10.0, free=5.0)
    return _mpcc("dempe", V, f, cons, lbx, V.vec(INF), V.vec(1.0), [x - z ** 2], [w], 28.25,
                 lo, hi, None, "Dempe 1992; Luo, Pang & Ralph 1996 p. 354; MacMPEC dempe.mod",
                 note="infimum not attained: w -> infinity")


@register_problem("mpcc-desilva", "mpcc", tags=TEST_SET)
def desilva() -> ProblemDef:
    """desilva: two decoupled bilevel programs with ball-constrained followers, f* = -1.

    F. Facchinei, H. Jiang & L. Qi, "A smoothing method for mathematical programs with
    equilibrium constraints", Math. Programming 85:107-134, 1999, problem 5 (after DeSilva,
    1978); MacMPEC ``desilva.mod``. Solution x = y = (0.5, 0.5), l = 0 (biactive pairs).
    """
    V = _Vars(x=2, y=2, l=2)
    x, y, l = V["x"], V["y"], V["l"]
    f = x[0] ** 2 - 2 * x[0] + x[1] ** 2 - 2 * x[1] + y[0] ** 2 + y[1] ** 2
    cons = [_eq(2 * y[i] - 2 * x[i] + 2 * (y[i] - 1) * l[i]) for i in range(2)]
    G = [0.25 - (y[i] - 1) ** 2 for i in range(2)]
    lbx = V.vec(-INF, x=0, l=0)
    ubx = V.vec(INF, x=2)
    lo, hi = V.vec(0.0), V.vec(2.0, l=5.0)
    return _mpcc("desilva", V, f, cons, lbx, ubx, V.vec(0.0), G, [l[0], l[1]], -1.0, lo, hi,
                 V.vec(0.0, x=0.5, y=0.5), "Facchinei, Jiang & Qi 1999 (5); MacMPEC desilva.mod")


@register_problem("mpcc-stackelberg1", "mpcc", tags=TEST_SET)
def stackelberg1() -> ProblemDef:
    """stackelberg1: Stackelberg leader-follower game, f* = -9800/3 ~ -3266.67.

    Facchinei, Jiang & Qi 1999, problem 6; MacMPEC ``stackelberg1.mod``. min x^2/2 + xy/2 - 95x,
    0 <= x <= 200, 2y + x/2 - 100 - l = 0, 0 <= y ⟂ l >= 0. Solution x = 280/3, y = 80/3, l = 0.
    """
    V = _Vars(x=1, y=1, l=1)
    x, y, l = V["x"], V["y"], V["l"]
    f = 0.5 * x ** 2 + 0.5 * x * y - 95 * x
    cons = [_eq(2 * y + 0.5 * x - 100 - l)]
    lbx = V.vec(0.0)
    ubx = V.vec(INF, x=200)
    lo, hi = V.vec(0.0), V.vec(100.0, x=200)
    return _mpcc("stackelberg1", V, f, cons, lbx, ubx, V.vec(0.0), [y], [l], -9800.0 / 3, lo, hi,
                 V.vec(0.0, x=280 / 3, y=80 / 3), "Facchinei, Jiang & Qi 1999 (6); MacMPEC")


@register_problem("mpcc-nash1", "mpcc", tags=TEST_SET)
def nash1() -> ProblemDef:
    """nash1: find a two-player Nash equilibrium closest to a leader's choice, f* = 0.

    Facchinei, Jiang & Qi 1999, problem 9; MacMPEC ``nash1.mod`` (data nash1a: start 0).
    min ((x1-y1)^2 + (x2-y2)^2)/2, 0 <= x <= 10, the players' stationarity
    -34 + 2y1 + 8/3 y2 + l1 = 0, -24.25 + 1.25y1 + 2y2 + l2 = 0 and
    0 <= (15 - x2 - y1, 15 - x1 - y2) ⟂ l >= 0. Solution x = y = (5, 9), l = 0.
    """
    V = _Vars(x=2, y=2, l=2)
    x, y, l = V["x"], V["y"], V["l"]
    f = 0.5 * ((x[0] - y[0]) ** 2 + (x[1] - y[1]) ** 2)
    cons = [_eq(-34 + 2 * y[0] + 8.0 / 3.0 * y[1] + l[0]),
            _eq(-24.25 + 1.25 * y[0] + 2 * y[1] + l[1])]
    G = [-x[1] - y[0] + 15, -x[0] - y[1] + 15]
    lbx = V.vec(-INF, x=0, l=0)
    ubx = V.vec(INF, x=10)
    lo, hi = V.vec(0.0), V.vec(10.0, l=20.0)
    return _mpcc("nash1", V, f, cons, lbx, ubx, V.vec(0.0), G, [l[0], l[1]], 0.0, lo, hi,
                 V.vec(0.0, x=[5, 9], y=[5, 9]), "Facchinei, Jiang & Qi 1999 (9); MacMPEC")


@register_problem("mpcc-gauvin", "mpcc", tags=TEST_SET)
def gauvin() -> ProblemDef:
    """gauvin: bilevel program with a box-constrained follower written as an MCP, f* = 20.

    J. Gauvin & G. Savard, working paper G9037, GERAD, 1992 (via MPECLIB, Dirkse & Ferris);
    MacMPEC ``gauvin.mod``. min x^2 + (y-10)^2, 0 <= x <= 15,
    0 <= 4(x + 2y - 30) + u ⟂ y >= 0, 0 <= 20 - x - y ⟂ u >= 0. Solution (2, 14, 0).
    """
    V = _Vars(x=1, y=1, u=1)
    x, y, u = V["x"], V["y"], V["u"]
    f = x ** 2 + (y - 10) ** 2
    G = [4 * (x + 2 * y - 30) + u, 20 - x - y]
    lbx = V.vec(0.0)
    ubx = V.vec(INF, x=15)
    lo, hi = V.vec(0.0), V.vec(20.0, x=15)
    return _mpcc("gauvin", V, f, [], lbx, ubx, V.vec(0.0, x=7.5, u=1.0), G, [y, u], 20.0, lo, hi,
                 V.vec(0.0, x=2, y=14), "Gauvin & Savard 1992; MPECLIB; MacMPEC gauvin.mod")


# --------------------------------------------------------------------------------------------
# small MPCCs on degeneracy and stationarity concepts
# --------------------------------------------------------------------------------------------
@register_problem("mpcc-ralph1", "mpcc", tags=TEST_SET)
def ralph1() -> ProblemDef:
    """ralph1: LPEC that is B-stationary but not strongly stationary at its solution, f* = 0.

    D. Ralph (Judge Institute, Cambridge); MacMPEC ``ralph1.mod`` (its first objective).
    min 2x - y, x >= 0, 0 <= y ⟂ y - x >= 0. Solution (0, 0).
    """
    V = _Vars(x=1, y=1)
    x, y = V["x"], V["y"]
    lbx = V.vec(0.0)
    return _mpcc("ralph1", V, 2 * x - y, [], lbx, V.vec(INF), V.vec(0.0), [y], [y - x], 0.0,
                 V.vec(0.0), V.vec(2.0), V.vec(0.0), "D. Ralph; MacMPEC ralph1.mod")


@register_problem("mpcc-ralph2", "mpcc", tags=TEST_SET)
def ralph2() -> ProblemDef:
    """ralph2: indefinite QPEC, the origin is the solution but not a local minimiser of the NLP
    without complementarity, f* = 0.

    D. Ralph; MacMPEC ``ralph2.mod``. min x^2 + y^2 - 4xy, 0 <= x ⟂ y >= 0, start (1, 1).
    """
    V = _Vars(x=1, y=1)
    x, y = V["x"], V["y"]
    f = x ** 2 + y ** 2 - 4 * x * y
    return _mpcc("ralph2", V, f, [], V.vec(-INF), V.vec(INF), V.vec(1.0), [x], [y], 0.0,
                 V.vec(0.0), V.vec(2.0), V.vec(0.0), "D. Ralph; MacMPEC ralph2.mod")


@register_problem("mpcc-scholtes1", "mpcc", tags=TEST_SET)
def scholtes1() -> ProblemDef:
    """scholtes1: nonlinear complementarity with exponentials, f* = 2 at (0, 2.5, 0).

    S. Scholtes, "Convergence properties of a regularization scheme for MPCCs", SIAM J. Optim.
    11(4):918-936, 2001 (Judge Institute report 26/1997); MacMPEC ``scholtes1.mod``.
    min (x+1)^2 + (y1-2.5)^2 + (y2+1)^2, y2 >= 0, 0 <= y1 - e^x - e^{y2} ⟂ x >= 0; start 1.
    """
    V = _Vars(x=1, y=2)
    x, y = V["x"], V["y"]
    f = (x + 1) ** 2 + (y[0] - 2.5) ** 2 + (y[1] + 1) ** 2
    G = [-ca.exp(x) + y[0] - ca.exp(y[1])]
    lbx = V.vec(-INF, x=0)
    return _mpcc("scholtes1", V, f, [_ge(y[1], 0.0)], lbx, V.vec(INF), V.vec(1.0), G, [x], 2.0,
                 V.vec(0.0, y=[-1, 0]), V.vec(3.0), V.vec(0.0, y=[2.5, 0]),
                 "Scholtes 2001; MacMPEC scholtes1.mod")


@register_problem("mpcc-scholtes2", "mpcc", tags=TEST_SET)
def scholtes2() -> ProblemDef:
    """scholtes2: as scholtes1 with another objective; the solution is biactive, f* = 15.

    Scholtes 2001; MacMPEC ``scholtes2.mod``. min (x+1)^2 + y1^2 + 10(y2+1)^2, same constraints
    as scholtes1. Solution (0, 2, 0): both sides of the pair vanish.
    """
    V = _Vars(x=1, y=2)
    x, y = V["x"], V["y"]
    f = (x + 1) ** 2 + y[0] ** 2 + 10 * (y[1] + 1) ** 2
    G = [-ca.exp(x) + y[0] - ca.exp(y[1])]
    lbx = V.vec(-INF, x=0)
    return _mpcc("scholtes2", V, f, [_ge(y[1], 0.0)], lbx, V.vec(INF), V.vec(1.0), G, [x], 15.0,
                 V.vec(0.0, y=[-1, 0]), V.vec(3.0), V.vec(0.0, y=[2, 0]),
                 "Scholtes 2001; MacMPEC scholtes2.mod")


@register_problem("mpcc-scholtes3", "mpcc", tags=TEST_SET)
def scholtes3() -> ProblemDef:
    """scholtes3: min ((x1-1)^2 + (x2-1)^2)/2, 0 <= x1 ⟂ x2 >= 0; two global solutions, f* = 0.5.

    Scholtes 2001; MacMPEC ``scholtes3.mod`` (start near the biactive origin, (1e-4, 1e-4)).
    """
    V = _Vars(x=2)
    x = V["x"]
    f = 0.5 * ((x[0] - 1) ** 2 + (x[1] - 1) ** 2)
    return _mpcc("scholtes3", V, f, [], V.vec(0.0), V.vec(INF), V.vec(1e-4), [x[0]], [x[1]], 0.5,
                 V.vec(0.0), V.vec(2.0), np.array([1.0, 0.0]), "Scholtes 2001; MacMPEC")


@register_problem("mpcc-scholtes4", "mpcc", tags=TEST_SET)
def scholtes4() -> ProblemDef:
    """scholtes4: LPEC whose solution (origin) violates MPCC-LICQ, f* = 0.

    Scholtes 2001; MacMPEC ``scholtes4.mod``. min z1 + z2 - z3, z3 <= 4 z1, z3 <= 4 z2,
    0 <= z1 ⟂ z2 >= 0, start (0, 1, 0). MacMPEC lists -3.07e-7, a relaxation artefact: on either
    branch z3 <= 0 and f >= 0.
    """
    V = _Vars(z=3)
    z = V["z"]
    cons = [_le(-4 * z[0] + z[2], 0.0), _le(-4 * z[1] + z[2], 0.0)]
    lbx = np.array([0.0, 0.0, -INF])
    return _mpcc("scholtes4", V, z[0] + z[1] - z[2], cons, lbx, V.vec(INF),
                 np.array([0.0, 1.0, 0.0]), [z[0]], [z[1]], 0.0, np.array([0.0, 0.0, -2.0]),
                 V.vec(2.0), V.vec(0.0), "Scholtes 2001; MacMPEC scholtes4.mod",
                 macmpec_f=-3.07336e-7)


@register_problem("mpcc-scholtes5", "mpcc", tags=TEST_SET)
def scholtes5() -> ProblemDef:
    """scholtes5: one variable complementary to two others, f* = 1 at (1, 2, 0).

    Scholtes 2001; MacMPEC ``scholtes5.mod``. min (z1-1)^2 + (z2-2)^2 + (z3+1)^2,
    0 <= z1 ⟂ z3 >= 0, 0 <= z2 ⟂ z3 >= 0.
    """
    V = _Vars(z=3)
    z = V["z"]
    f = (z[0] - 1) ** 2 + (z[1] - 2) ** 2 + (z[2] + 1) ** 2
    return _mpcc("scholtes5", V, f, [], V.vec(0.0), V.vec(INF), V.vec(0.0), [z[0], z[1]],
                 [z[2], z[2]], 1.0, V.vec(0.0), V.vec(3.0), np.array([1.0, 2.0, 0.0]),
                 "Scholtes 2001; MacMPEC scholtes5.mod")


def _kth(name: str, f_of: Any, f_best: float, sol: Sequence[float], doc: str) -> ProblemDef:
    V = _Vars(z=2)
    z = V["z"]
    return _mpcc(name, V, f_of(z[0], z[1]), [], V.vec(0.0), V.vec(INF), np.array([0.0, 1.0]),
                 [z[0]], [z[1]], f_best, V.vec(0.0), V.vec(2.0), np.asarray(sol, float),
                 f"MacMPEC {name}.mod (simple MPEC); {doc}")


@register_problem("mpcc-kth1", "mpcc", tags=TEST_SET)
def kth1() -> ProblemDef:
    """kth1: min z1 + z2, 0 <= z1 ⟂ z2 >= 0; biactive solution (0, 0), f* = 0 (MacMPEC)."""
    return _kth("kth1", lambda a, b: a + b, 0.0, [0, 0], "biactive solution")


@register_problem("mpcc-kth2", "mpcc", tags=TEST_SET)
def kth2() -> ProblemDef:
    """kth2: min z1 + (z2-1)^2, 0 <= z1 ⟂ z2 >= 0; solution (0, 1), f* = 0 (MacMPEC)."""
    return _kth("kth2", lambda a, b: a + (b - 1) ** 2, 0.0, [0, 1], "nondegenerate solution")


@register_problem("mpcc-kth3", "mpcc", tags=TEST_SET)
def kth3() -> ProblemDef:
    """kth3: min (z1-1)^2/2 + (z2-1)^2, 0 <= z1 ⟂ z2 >= 0; global (0, 1), f* = 0.5 (MacMPEC);
    the other branch's (1, 0) is a local solution with f = 1."""
    return _kth("kth3", lambda a, b: 0.5 * (a - 1) ** 2 + (b - 1) ** 2, 0.5, [0, 1],
                "a local solution (1, 0) with f = 1")


@register_problem("mpcc-jr1", "mpcc", tags=TEST_SET)
def jr1() -> ProblemDef:
    """jr1: min (z1-1)^2 + z2^2, 0 <= z2 - z1 ⟂ z2 >= 0; f* = 0.5 at (0.5, 0.5).

    H. Jiang & D. Ralph, "Smooth SQP methods for mathematical programs with nonlinear
    complementarity constraints", SIAM J. Optim. 10(3):779-808, 2000; MacMPEC ``jr1.mod``.
    """
    V = _Vars(z=2)
    z = V["z"]
    f = (z[0] - 1) ** 2 + z[1] ** 2
    return _mpcc("jr1", V, f, [], np.array([-INF, 0.0]), V.vec(INF), V.vec(0.0), [z[1] - z[0]],
                 [z[1]], 0.5, np.array([-1.0, 0.0]), V.vec(2.0), V.vec(0.5),
                 "Jiang & Ralph 2000; MacMPEC jr1.mod")


@register_problem("mpcc-jr2", "mpcc", tags=TEST_SET)
def jr2() -> ProblemDef:
    """jr2: min (z2-1)^2 + z1^2, 0 <= z2 - z1 ⟂ z2 >= 0; f* = 0.5 at (0.5, 0.5); the origin is
    a spurious M-stationary point (multipliers 0 and -2) that relaxation methods can reach.

    Jiang & Ralph 2000; MacMPEC ``jr2.mod``.
    """
    V = _Vars(z=2)
    z = V["z"]
    f = (z[1] - 1) ** 2 + z[0] ** 2
    return _mpcc("jr2", V, f, [], np.array([-INF, 0.0]), V.vec(INF), V.vec(0.0), [z[1] - z[0]],
                 [z[1]], 0.5, np.array([-1.0, 0.0]), V.vec(2.0), V.vec(0.5),
                 "Jiang & Ralph 2000; MacMPEC jr2.mod")


def _scale(name: str, f_of: Any, f_best: float, sol: Sequence[float]) -> ProblemDef:
    V = _Vars(x=2)
    x = V["x"]
    return _mpcc(name, V, f_of(x[0], x[1], 100.0), [], V.vec(-INF), V.vec(INF), V.vec(0.0),
                 [x[0]], [x[1]], f_best, V.vec(0.0), V.vec(2.0), np.asarray(sol, float),
                 f"MacMPEC {name}.mod (badly scaled variant of 0 <= x1 ⟂ x2 >= 0, a = 100)")


@register_problem("mpcc-scale1", "mpcc", tags=TEST_SET)
def scale1() -> ProblemDef:
    """scale1: min (100 x1 - 1)^2 + (x2-1)^2, 0 <= x1 ⟂ x2 >= 0; f* = 1 at (0, 1) or (0.01, 0)."""
    return _scale("scale1", lambda a, b, s: (s * a - 1) ** 2 + (b - 1) ** 2, 1.0, [0, 1])


@register_problem("mpcc-scale2", "mpcc", tags=TEST_SET)
def scale2() -> ProblemDef:
    """scale2: min 100 (x1-1)^2 + (x2-1)^2, 0 <= x1 ⟂ x2 >= 0; f* = 1 at (1, 0)."""
    return _scale("scale2", lambda a, b, s: s * (a - 1) ** 2 + (b - 1) ** 2, 1.0, [1, 0])


@register_problem("mpcc-scale3", "mpcc", tags=TEST_SET)
def scale3() -> ProblemDef:
    """scale3: min (100 x1 - 1)^2 + 100 (x2-1)^2, 0 <= x1 ⟂ x2 >= 0; f* = 1 at (0, 1)."""
    return _scale("scale3", lambda a, b, s: (s * a - 1) ** 2 + s * (b - 1) ** 2, 1.0, [0, 1])


@register_problem("mpcc-scale4", "mpcc", tags=TEST_SET)
def scale4() -> ProblemDef:
    """scale4: min (100 x1 - 1)^2 + (100 x2 - 1)^2, 0 <= x1 ⟂ x2 >= 0; f* = 1 at (0, 0.01)."""
    return _scale("scale4", lambda a, b, s: (s * a - 1) ** 2 + (s * b - 1) ** 2, 1.0, [0, 0.01])


@register_problem("mpcc-scale5", "mpcc", tags=TEST_SET)
def scale5() -> ProblemDef:
    """scale5: min 100 (x1-1)^2 + 100 (x2-1)^2, 0 <= x1 ⟂ x2 >= 0; f* = 100 at (1, 0)."""
    return _scale("scale5", lambda a, b, s: s * (a - 1) ** 2 + s * (b - 1) ** 2, 100.0, [1, 0])


@register_problem("mpcc-df1", "mpcc", tags=TEST_SET)
def df1() -> ProblemDef:
    """df1: nonlinear complementarity with extra inequality constraints, f* = 0 at (1, 0).

    MacMPEC ``df1.mod`` (S. Leyffer). min (x-1-y)^2, -1 <= x <= 2, x^2 <= 2,
    (x-1)^2 + (y-1)^2 <= 3, 0 <= y - x^2 + 1 ⟂ y >= 0; the solution is biactive.
    """
    V = _Vars(x=1, y=1)
    x, y = V["x"], V["y"]
    cons = [_le(x ** 2, 2.0), _le((x - 1) ** 2 + (y - 1) ** 2, 3.0)]
    lbx = np.array([-1.0, 0.0])
    ubx = np.array([2.0, INF])
    return _mpcc("df1", V, (x - 1 - y) ** 2, cons, lbx, ubx, V.vec(0.0), [y - x ** 2 + 1], [y],
                 0.0, np.array([-1.0, 0.0]), np.array([2.0, 2.0]), np.array([1.0, 0.0]),
                 "MacMPEC df1.mod")


# --------------------------------------------------------------------------------------------
# bilevel linear programs of Floudas et al., chapter 9 (MacMPEC ex9.1.x): LPCCs
# --------------------------------------------------------------------------------------------
_FLOUDAS = ("C.A. Floudas et al., Handbook of Test Problems in Local and Global Optimization, "
            "Kluwer 1999 (Nonconvex Optim. Appl. 33), ch. 9; MacMPEC ")


def _lpcc(name: str, V: _Vars, f: ca.SX, cons: list, n_pairs: int, f_best: float,
          width: float, free: Sequence[str] = (),
          note: str = "") -> ProblemDef:
    """A bilevel LP in KKT form: l_i ⟂ s_i for the lower level's slacks, everything >= 0 except
    the blocks named in ``free``; start at 0 as in the .mod files."""
    lbx = V.vec(0.0, **{b: -INF for b in free})
    lo, hi = _box(V, lbx, width)
    s, l = V["s"], V["l"]
    return _mpcc(name, V, f, cons, lbx, V.vec(INF), V.vec(0.0), [l[i] for i in range(n_pairs)],
                 [s[i] for i in range(n_pairs)], f_best, lo, hi, _lpcc_solution(name),
                 _FLOUDAS + f"{name}.mod" + (f"; {note}" if note else ""))


@register_problem("mpcc-ex9.1.1", "mpcc", tags=TEST_SET)
def ex9_1_1() -> ProblemDef:
    """ex9.1.1: bilevel LP (Clark & Westerberg 1990; Floudas et al. 9.2.2), f* = -13.

    Written as in MacMPEC, including its kt2 row 4 l2 - 2 l2 - 3 l3 = 0 ("is there a mistake in
    kt2? l[2] appears twice", says the .mod file); f* refers to that statement.
    """
    V = _Vars(y1=1, y2=1, x=1, s=5, l=5)
    y1, y2, x, s, l = V["y1"], V["y2"], V["x"], V["s"], V["l"]
    cons = [_eq(-2 * x + y1 + 4 * y2 + s[0], 16), _eq(8 * x + 3 * y1 - 2 * y2 + s[1], 48),
            _eq(-2 * x + y1 - 3 * y2 + s[2], -12), _eq(-y1 + s[3]), _eq(y1 + s[4], 4),
            _eq(-1 + l[0] + 3 * l[1] + l[2] - l[3] + l[4]), _eq(4 * l[1] - 2 * l[1] - 3 * l[2])]
    return _lpcc("ex9.1.1", V, -x - 3 * y1 + 2 * y2, cons, 5, -13.0, 20.0,
                 free=("y1", "y2"), note="kt2 kept as published")


@register_problem("mpcc-ex9.1.2", "mpcc", tags=TEST_SET)
def ex9_1_2() -> ProblemDef:
    """ex9.1.2: bilevel LP (Liu & Hart 1994; Floudas et al. 9.2.3), f* = -16 (continuous y).

    MacMPEC declares the follower's y binary and lists f = -6.25 (y = 1, x = 3.25). An NLP
    cannot keep y integer, so y is continuous here, and the continuous problem's global optimum,
    found by enumerating all 16 branches, is f* = -16 at x = y = 4 (the follower solves
    min y s.t. -x + y <= 3, x + 2y <= 12, 4x - y <= 12, y >= 0, hence y = max(0, 4x - 12)).
    """
    V = _Vars(x=1, y=1, s=4, l=4)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_eq(-x + y + s[0], 3), _eq(x + 2 * y + s[1], 12), _eq(4 * x - y + s[2], 12),
            _eq(-y + s[3]), _eq(l[0] + 2 * l[1] - l[2] - l[3], -1)]
    return _lpcc("ex9.1.2", V, -x - 3 * y, cons, 4, -16.0, 15.0,
                 note="y relaxed from binary to continuous; MacMPEC f = -6.25 for binary y")


@register_problem("mpcc-ex9.1.3", "mpcc", tags=TEST_SET)
def ex9_1_3() -> ProblemDef:
    """ex9.1.3: bilevel LP with three free lower-level multipliers mu, f* = -29.2.

    Floudas et al. ch. 9, MacMPEC ``ex9.1.3.mod``; the unused x3 of the .mod file is dropped (as
    AMPL's presolve does: 23 variables).
    """
    V = _Vars(y=6, mu=3, x=2, s=6, l=6)
    y, mu, x, s, l = V["y"], V["mu"], V["x"], V["s"], V["l"]
    cons = [_eq(-y[0] + y[1] + y[2] + y[3], 1),
            _eq(-y[0] + 2 * y[1] - 0.5 * y[2] + y[4] + 2 * x[0], 1),
            _eq(2 * y[0] - y[1] - 0.5 * y[2] + y[5] + 2 * x[1], 1)]
    cons += [_eq(-y[i] + s[i]) for i in range(6)]
    cons += [_eq(1 - mu[0] - mu[1] + 2 * mu[2] - l[0]), _eq(1 + mu[0] + 2 * mu[1] - mu[2] - l[1]),
             _eq(2 + mu[0] - 0.5 * mu[1] - 0.5 * mu[2] - l[2])]
    cons += [_eq(mu[i] - l[3 + i]) for i in range(3)]
    f = 4 * y[0] - 40 * y[1] - 4 * y[2] - 8 * x[0] - 4 * x[1]
    return _lpcc("ex9.1.3", V, f, cons, 6, -29.2, 10.0, free=("mu",))


@register_problem("mpcc-ex9.1.4", "mpcc", tags=TEST_SET)
def ex9_1_4() -> ProblemDef:
    """ex9.1.4: bilevel LP in two variables (Floudas et al. ch. 9, MacMPEC), f* = -37."""
    V = _Vars(x=1, y=1, s=4, l=4)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_eq(-2 * x + y + s[0]), _eq(2 * x + 5 * y + s[1], 108), _eq(2 * x - 3 * y + s[2], -4),
            _eq(-y + s[3]), _eq(l[0] + 5 * l[1] - 3 * l[2] - l[3], -1)]
    return _lpcc("ex9.1.4", V, x - 4 * y, cons, 4, -37.0, 30.0)


@register_problem("mpcc-ex9.1.5", "mpcc", tags=TEST_SET)
def ex9_1_5() -> ProblemDef:
    """ex9.1.5: bilevel LP with a two-variable follower (Floudas et al. ch. 9), f* = -1."""
    V = _Vars(x=1, y1=1, y2=1, s=5, l=5)
    x, y1, y2, s, l = V["x"], V["y1"], V["y2"], V["s"], V["l"]
    cons = [_eq(x + y1 + s[0], 1), _eq(x + y2 + s[1], 1), _eq(y1 + y2 + s[2], 1),
            _eq(-y1 + s[3]), _eq(-y2 + s[4]), _eq(l[0] + l[2] - l[3], 1),
            _eq(l[1] + l[2] - l[4], 1)]
    return _lpcc("ex9.1.5", V, -x + 10 * y1 - y2, cons, 5, -1.0, 3.0)


@register_problem("mpcc-ex9.1.6", "mpcc", tags=TEST_SET)
def ex9_1_6() -> ProblemDef:
    """ex9.1.6: bilevel LP over a pentagon (Floudas et al. ch. 9, MacMPEC), f* = -49."""
    V = _Vars(x=1, y=1, s=6, l=6)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_eq(-x - 2 * y + s[0], -10), _eq(x - 2 * y + s[1], 6), _eq(2 * x - y + s[2], 21),
            _eq(x + 2 * y + s[3], 38), _eq(-x + 2 * y + s[4], 18), _eq(-y + s[5]),
            _eq(3 - 2 * l[0] - 2 * l[1] - l[2] + 2 * l[3] + 2 * l[4] - l[5])]
    return _lpcc("ex9.1.6", V, -x - 3 * y, cons, 6, -49.0, 40.0)


@register_problem("mpcc-ex9.1.7", "mpcc", tags=TEST_SET)
def ex9_1_7() -> ProblemDef:
    """ex9.1.7: bilevel LP, two leader and three follower variables (Floudas et al.), f* = -26."""
    V = _Vars(x=2, y=3, s=6, l=6)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_eq(-y[0] + y[1] + y[2] + s[0], 1),
            _eq(2 * x[0] - y[0] + 2 * y[1] - 0.5 * y[2] + s[1], 1),
            _eq(2 * x[1] + 2 * y[0] - y[1] - 0.5 * y[2] + s[2], 1),
            _eq(-y[0] + s[3]), _eq(-y[1] + s[4]), _eq(-y[2] + s[5]),
            _eq(-l[0] - l[1] + 2 * l[2] - l[3], -1), _eq(l[0] + 2 * l[1] - l[2] - l[4], -1),
            _eq(l[0] - 0.5 * l[1] - 0.5 * l[2] - l[5], -2)]
    f = -8 * x[0] - 4 * x[1] + 4 * y[0] - 40 * y[1] + 4 * y[2]
    return _lpcc("ex9.1.7", V, f, cons, 6, -26.0, 10.0)


@register_problem("mpcc-ex9.1.8", "mpcc", tags=TEST_SET)
def ex9_1_8() -> ProblemDef:
    """ex9.1.8: bilevel LP with a leader constraint x1 + x2 <= 2 (Floudas et al.), f* = -3.25.

    The .mod file declares five pairs but only four lower-level rows: the fifth pair l5 ⟂ s5 is
    free and kept (MacMPEC's 14 variables). ex9.1.10 is this problem plus an unused variable.
    """
    V = _Vars(x=2, y=2, s=5, l=5)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_le(x[0] + x[1], 2), _eq(-2 * x[0] + y[0] - y[1] + s[0], -2.5),
            _eq(x[0] - 3 * x[1] + y[1] + s[1], 2), _eq(-y[0] + s[2]), _eq(-y[1] + s[3]),
            _eq(l[0] - l[2], 4), _eq(l[0] + l[1] - l[3], -1)]
    return _lpcc("ex9.1.8", V, -2 * x[0] + x[1] + 0.5 * y[0], cons, 5, -3.25,
                 5.0)


@register_problem("mpcc-ex9.1.9", "mpcc", tags=TEST_SET)
def ex9_1_9() -> ProblemDef:
    """ex9.1.9: bilevel LP (Floudas et al. ch. 9, MacMPEC), f* = 28/9 ~ 3.11111."""
    V = _Vars(x=1, y=1, s=5, l=5)
    x, y, s, l = V["x"], V["y"], V["s"], V["l"]
    cons = [_eq(-x - 0.5 * y + s[0], -2), _eq(-0.25 * x + y + s[1], 2),
            _eq(x + 0.5 * y + s[2], 8), _eq(x - 2 * y + s[3], 2), _eq(-y + s[4]),
            _eq(-0.5 * l[0] + l[1] + 0.5 * l[2] - 2 * l[3] - l[4], 1)]
    return _lpcc("ex9.1.9", V, x + y, cons, 5, 28.0 / 9.0, 10.0)


#: solutions of the LPCCs, from enumerating the complementarity branches (an LP each)
_SOL: dict[str, list[float]] = {
    # y1, y2, x | s | l
    "ex9.1.1": [4, 2, 5, 14, 0, 0, 4, 0, 0, 3 / 11, 2 / 11, 0, 0],
    # x, y | s | l
    "ex9.1.2": [4, 4, 3, 0, 0, 4, 0, 0, 1, 0],
    # y | mu | x | s | l
    "ex9.1.3": [0, 0.6, 0.4, 0, 0, 0, 0, 1, 3, 0, 0.9, 0, 0.6, 0.4, 0, 0, 0, 6, 0, 0, 0, 1, 3],
    "ex9.1.4": [19, 14, 24, 0, 0, 14, 0, 0, 1 / 3, 0],
    # x, y1, y2 | s | l
    "ex9.1.5": [0, 0, 1, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0],
    "ex9.1.6": [16, 11, 28, 12, 0, 0, 12, 11, 0, 0, 3, 0, 0, 0],
    # x | y | s | l
    "ex9.1.7": [0, 0.9, 0, 0.6, 0.4, 0, 0, 0, 0, 0.6, 0.4, 0, 1, 3, 6, 0, 0],
    "ex9.1.8": [2, 0, 1.5, 0, 0, 0, 1.5, 0, 0, 4, 0, 0, 5, 0],
    "ex9.1.9": [8 / 9, 20 / 9, 0, 0, 6, 50 / 9, 20 / 9, 0, 1, 0, 0, 0],
}


def _lpcc_solution(name: str) -> np.ndarray | None:
    sol = _SOL.get(name)
    return None if sol is None else np.asarray(sol, float)
