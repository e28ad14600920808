"""Small textbook problems with known optima, used to check solvers and the KKT verifier.

- ``hs071``: Hock & Schittkowski problem 71 (the Ipopt tutorial problem), f* = 17.0140173.
- ``eq-qp``: min 1/2 x'Qx + c'x s.t. Ax = b, a strictly convex equality QP solved in closed form.
- ``rosenbrock-box``: 2-D Rosenbrock restricted to a box that excludes (1, 1); the minimiser lies
  on the bound x1 <= 0.5 (f* = 0.25 at (0.5, 0.25)).
- ``mpcc-toy``: min (x-1)^2 + (y-1)^2 s.t. 0 <= x ⟂ y >= 0, f* = 1 at (1, 0) or (0, 1).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef
from robobench.problems.registry import register_problem

#: the report reads these as the classic MPCC test set (claim C6 groups problems by tag)
TEST_SET = ("mpcc-test-set",)

HS071_X = np.array([1.0, 4.74299963, 3.82114998, 1.37940829])
HS071_F = 17.014017289


@register_problem("hs071", "classic")
def hs071() -> ProblemDef:
    """Hock-Schittkowski 71: x1 x4 (x1+x2+x3) + x3, one product >= 25 and a sphere = 40."""
    x = ca.SX.sym("x", 4)
    f = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
    g = ca.vertcat(x[0] * x[1] * x[2] * x[3], ca.sumsqr(x))
    return ProblemDef(name="hs071", family="classic", x=x, f=f, g=g,
                      lbg=np.array([25.0, 40.0]), ubg=np.array([INF, 40.0]),
                      lbx=np.ones(4), ubx=5 * np.ones(4), x0=np.array([1.0, 5.0, 5.0, 1.0]),
                      f_best=HS071_F)


def eq_qp_data() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Q (SPD), c, A, b of the equality QP; fixed numbers so the optimum is reproducible."""
    Q = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    c = np.array([-1.0, 2.0, -3.0])
    A = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 2.0]])
    b = np.array([1.0, 0.5])
    return Q, c, A, b


def eq_qp_solution() -> tuple[np.ndarray, np.ndarray]:
    """(x*, lam*) from the KKT system [Q A'; A 0] [x; lam] = [-c; b] (lam in L = f + lam'g)."""
    Q, c, A, b = eq_qp_data()
    K = np.block([[Q, A.T], [A, np.zeros((2, 2))]])
    sol = np.linalg.solve(K, np.concatenate([-c, b]))
    return sol[:3], sol[3:]


@register_problem("eq-qp", "classic")
def eq_qp() -> ProblemDef:
    """A strictly convex 3-variable QP with two linear equalities, solved in closed form."""
    Q, c, A, b = eq_qp_data()
    x = ca.SX.sym("x", 3)
    f = 0.5 * ca.mtimes([x.T, ca.DM(Q), x]) + ca.dot(ca.DM(c), x)
    g = ca.mtimes(ca.DM(A), x)
    xs, _ = eq_qp_solution()
    return ProblemDef(name="eq-qp", family="classic", x=x, f=f, g=g, lbg=b, ubg=b,
                      lbx=-INF * np.ones(3), ubx=INF * np.ones(3), x0=np.zeros(3),
                      f_best=float(0.5 * xs @ Q @ xs + c @ xs))


@register_problem("rosenbrock-box", "classic")
def rosenbrock_box() -> ProblemDef:
    """Rosenbrock on [-2, 0.5] x [-2, 2]: the box cuts off (1, 1), the solution is on a bound."""
    x = ca.SX.sym("x", 2)
    f = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    return ProblemDef(name="rosenbrock-box", family="classic", x=x, f=f, g=ca.SX(0, 1),
                      lbg=np.zeros(0), ubg=np.zeros(0), lbx=np.array([-2.0, -2.0]),
                      ubx=np.array([0.5, 2.0]), x0=np.array([-1.2, 1.0]), f_best=0.25)


@register_problem("mpcc-toy", "mpcc", tags=TEST_SET)
def mpcc_toy() -> ProblemDef:
    """min (x-1)^2 + (y-1)^2 s.t. 0 <= x ⟂ y >= 0: degenerate, f* = 1 at (1,0) or (0,1)."""
    x = ca.SX.sym("x", 2)
    f = (x[0] - 1) ** 2 + (x[1] - 1) ** 2
    return ProblemDef(name="mpcc-toy", family="mpcc", x=x, f=f, g=ca.SX(0, 1),
                      lbg=np.zeros(0), ubg=np.zeros(0), lbx=-INF * np.ones(2),
                      ubx=INF * np.ones(2), x0=np.array([0.5, 0.5]), comp_G=x[0], comp_H=x[1],
                      start_lb=np.zeros(2), start_ub=2 * np.ones(2), f_best=1.0)
