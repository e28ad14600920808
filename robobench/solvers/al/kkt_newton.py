"""Newton acceleration of the augmented Lagrangian: Newton's method on the KKT system.

Near a solution the AL's outer loop converges only linearly (each outer iteration moves the
multipliers by ``mu (c - s)``) and its last subproblems are solved to a projected gradient at
the noise floor ``mu eps ||J||`` of the penalty term: on cart-pole N = 25 the AL was within
1e-7 of feasibility and stationarity after 56 inner iterations and then spent 7 outer
iterations and 16 more gradients drifting at 1e-8 (docs/al.md section 13). ALGENCAN's answer
(Birgin & Martínez 2008, "Improving ultimate convergence of an augmented Lagrangian method",
Optim. Methods Softw. 23) is to try Newton's method on the KKT system of the original problem
from the AL's point, with the active sets the AL identified, and to keep its iterates only
while they converge fast; the AL stays the globalization.

One attempt, from ``(x, y)`` with ``y = lam - mu (c - s)`` (the AL's first-order multiplier
estimate, AL sign: the Lagrangian is ``f - y'c``):

- active rows ``A``: equality rows and the inequality rows whose slack sits at a bound, with
  target ``t`` that bound; inactive rows keep ``y = 0``;
- binding variables: within ``eps`` of a bound with the Lagrangian's gradient pushing out of
  the box (as in the inner solver's epsilon-active set); the others are free;
- the step solves the regularized KKT system on the free variables::

      [ H + delta I    J_A' ] [ dx ]   [ -(grad f - J_A' y_A) ]
      [ J_A          -eps I ] [ w  ] = [ -(c_A - t)           ],    y_A <- y_A - w

  with the AL's own quasi-definite factorization (augmented.py, qdldl's LDL' with the
  inertia count; ``eps = min(1/mu, 1e-8)`` handles dependent rows) and IPOPT's inertia
  correction on ``delta`` when the reduced Hessian is not positive definite;
- an active inequality whose multiplier would change sign leaves the active set and the step
  is solved again (up to SIGN_FIXES times);
- the step is kept while the KKT residual ``E = max(feasibility, ||x - P(x - grad L)||)``
  falls by at least ``CONTRACTION`` per step (fast local convergence); when ``E`` reaches the
  final tolerances the run converges there. A step that does not contract, multipliers that
  keep changing sign, or a failed factorization ends the attempt: the
  AL resumes from its own point, and the attempt cost only its evaluations.

Problems with complementarity pairs are left to the complementarity end game
(complementarity.py): their product rows are degenerate (biactive pairs have dependent
gradients), where Newton's method on the KKT system loses its fast convergence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robobench.solvers.al.model import ALModel

#: E must fall at least by this factor per accepted step
CONTRACTION = 0.5
#: Newton steps of one attempt
MAX_STEPS = 8
#: non-contracting steps tolerated in a row, and how far E may grow in them
WATCHDOG, WATCHDOG_GROWTH = 2, 10.0
#: an attempt starts only from a point whose KKT residual is below this
START_RESIDUAL = 1e2
#: regularization of the constraint block: at most this (dependent rows stay solvable)
EPS_MAX = 1e-8
#: inertia correction of the (1,1) block: first trial, growth, cap
DELTA0, KAPPA, DELTA_MAX = 1e-8, 10.0, 1e4
#: the shift of the "unshifted" factorization (as inner_newton's DELTA_TINY: an exact zero
#: pivot breaks LDL' without pivoting; iterative refinement removes it from the step)
TINY = 1e-9
#: re-solves of one step after dropping inequality rows whose multiplier changed sign
SIGN_FIXES = 3
#: epsilon-active set of the bounds
EPS_ACTIVE = 1e-3


@dataclass
class Attempt:
    """What one acceleration attempt ended with."""

    x: np.ndarray
    y: np.ndarray
    feas: float
    stat: float
    steps: int
    converged: bool
    why: str


class KKTNewton:
    """Newton on the KKT system from the AL's point (module docstring). One instance per
    outer loop: the symbolic factorization is done once."""

    def __init__(self, model: ALModel):
        self.model = model
        self._aug = model.structure.augmented("kkt")
        self.attempts = 0
        self.steps = 0
        #: the regularization of the last step's factorization
        self.last_delta = 0.0

    def residuals(self, x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray,
                                                               np.ndarray]:
        """(feasibility, stationarity, grad L, active rows) at (x, y) in the model's (row
        scaled) space: feasibility ``max |c - P(c)|`` over all rows, stationarity the
        projected gradient of ``f - y'c`` on the box. Costs one gradient and Jacobian."""
        model = self.model
        c = model.constraint_values(x)
        proj = np.minimum(np.maximum(c, model.lbg), model.ubg)
        feas = float(np.abs(c - proj).max(initial=0.0))
        gl = model.lagrangian_gradient(x, y)
        stat = float(np.abs(model.pg_vector(x, gl)).max(initial=0.0))
        return feas, stat, gl, self._active(c, y)

    def _infeasibility_unscaled(self, x: np.ndarray) -> float:
        """``max |c - P(c)| / D``: the violation of the NLP's own rows (row scaling undone),
        measured on c itself. (The AL's ``residual_norm_unscaled`` measures ``c - s`` after
        the magic step with the outer (lam, mu), which is not the feasibility of a point
        whose multipliers came from Newton's method.)"""
        model = self.model
        c = model.constraint_values(x)
        v = (c - np.minimum(np.maximum(c, model.lbg), model.ubg)) / model.dg
        return float(np.abs(v).max(initial=0.0))

    def _active(self, c: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rows held at a bound: equalities, rows outside or on their bounds, and rows with a
        nonzero multiplier."""
        model = self.model
        eq = model.lbg == model.ubg
        return eq | (c <= model.lbg) | (c >= model.ubg) | (y != 0.0)

    def _targets(self, c: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The bound each active row is held at: by the sign of its multiplier (AL sign: a
        row at its lower bound has y >= 0), else the bound it violates or is nearest."""
        model = self.model
        lo, up = model.lbg, model.ubg
        near_lo = np.abs(c - lo) <= np.abs(c - up)
        at_lo = np.where(y > 0, True, np.where(y < 0, False, near_lo))
        return np.where(np.isfinite(lo) & (at_lo | ~np.isfinite(up)), lo, up)

    def attempt(self, x: np.ndarray, y: np.ndarray, omega: float, eta: float) -> Attempt:
        """Newton steps from (x, y) while E contracts; ``omega``/``eta`` are the final
        tolerances (feasibility also of the unscaled rows, as the outer loop's test)."""
        model = self.model
        self.attempts += 1
        y = y.copy()
        feas, stat, gl, active = self.residuals(x, y)
        e = max(feas, stat)
        best = Attempt(x, y, feas, stat, 0, False, f"start residual {e:.1e}")
        if not e <= START_RESIDUAL:
            return best
        e_best = e
        trial = 0
        eps_c = min(1.0 / model.mu, EPS_MAX)
        for k in range(1, MAX_STEPS + 1):
            c = model.constraint_values(x)
            t = self._targets(c, y)
            eps = min(EPS_ACTIVE, e)
            l, u = model.lbx, model.ubx
            binding = ((x - l <= eps) & (gl > 0)) | ((u - x <= eps) & (gl < 0))
            free = ~binding
            for _ in range(SIGN_FIXES + 1):
                step = self._solve(x, y, gl, c - t, free, active, eps_c)
                if step is None:
                    return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                                   "no factorization with the right inertia")
                dx, w = step
                yn = np.where(active, y - w, 0.0)
                wrong = self._wrong_signs(t, yn, active)
                if not wrong.any():
                    break
                # an active inequality whose multiplier would change sign leaves the active
                # set (primal-dual active-set step, Hintermüller, Ito & Kunisch 2002)
                active = active & ~wrong
                y = np.where(active, y, 0.0)
                gl = self.residuals(x, y)[2]  # x's derivatives are cached: no evaluation
            else:
                return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                               "inequality multipliers kept changing sign")
            xn = model.project(x + dx)
            feas_n, stat_n, gl_n, active_n = self.residuals(xn, yn)
            e_n = max(feas_n, stat_n)
            if not math.isfinite(e_n):
                return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                               "non-finite KKT residual")
            contracted = e_n <= CONTRACTION * e_best
            if not contracted:
                # watchdog (Chamberlain et al. 1982): Newton's first steps from outside its
                # region of fast convergence may raise E before it falls quadratically
                trial += 1
                if trial > WATCHDOG or e_n > WATCHDOG_GROWTH * e_best:
                    return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                                   f"E {e_best:.1e} -> {e_n:.1e} does not contract")
            self.steps += 1
            x, y, e, gl, active = xn, yn, e_n, gl_n, active_n | active
            if contracted:
                trial = 0
                e_best = e_n
                best = Attempt(x, y, feas_n, stat_n, k, False, "")
            if contracted and feas_n <= eta and stat_n <= omega and \
                    self._infeasibility_unscaled(x) <= eta:
                if self.last_delta > 0.0 and not self._minimizer_inertia(x, y, active, eps_c):
                    return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                                   "converged with a regularized Hessian: not a minimizer's "
                                   "inertia")
                return Attempt(x, y, feas_n, stat_n, k, True,
                               f"KKT residual {e_n:.1e} after {k} Newton step(s)")
        return Attempt(best.x, best.y, best.feas, best.stat, best.steps, False,
                       f"{MAX_STEPS} steps without reaching the tolerances")

    def _wrong_signs(self, t: np.ndarray, y: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Active inequality rows whose multiplier has the wrong sign for the bound they are
        held at (AL sign: ``y >= 0`` at a lower bound, ``<= 0`` at an upper one), beyond
        round-off; non-finite multipliers count as wrong everywhere."""
        model = self.model
        if not np.all(np.isfinite(y)):
            return active.copy()
        ineq = active & (model.lbg < model.ubg)
        if not ineq.any():
            return np.zeros_like(active)
        tol = 1e-10 * max(1.0, float(np.abs(y).max()))
        at_lo = ineq & (t == model.lbg)
        at_up = ineq & ~at_lo
        return (at_lo & (y < -tol)) | (at_up & (y > tol))

    def _minimizer_inertia(self, x: np.ndarray, y: np.ndarray, active: np.ndarray,
                           eps_c: float) -> bool:
        """Second-order test of a converged attempt whose last step needed a shift: the KKT
        matrix with every variable at a bound held fixed (the strictly active face, where a
        weakly active bound's direction is not free) has the inertia of a minimizer
        unshifted (reduced Hessian positive definite on the null space of the active rows)."""
        model = self.model
        hv, jv, _ = model.kkt_values(x, y)
        free = (x > model.lbx) & (x < model.ubx)
        K = self._aug.matrix(hv, jv, free, active, 1.0 / eps_c, TINY)
        return self._aug.factorize(K)

    def _solve(self, x: np.ndarray, y: np.ndarray, gl: np.ndarray, cres: np.ndarray,
               free: np.ndarray, active: np.ndarray, eps_c: float
               ) -> tuple[np.ndarray, np.ndarray] | None:
        """(dx, w) of the regularized KKT system, or None without a factorization of the
        right inertia up to DELTA_MAX."""
        model = self.model
        hv, jv, _ = model.kkt_values(x, y)
        delta = 0.0
        while delta <= DELTA_MAX:
            K = self._aug.matrix(hv, jv, free, active, 1.0 / eps_c, delta or TINY)
            if self._aug.factorize(K):
                self.last_delta = delta
                rhs = np.concatenate([np.where(free, -gl, 0.0), np.where(active, -cres, 0.0)])
                shift = None if delta else np.concatenate([free * TINY, np.zeros(model.m)])
                z = self._aug.solve(K, rhs, shift)
                if not np.all(np.isfinite(z)):
                    return None
                return z[:model.n] * free, z[model.n:]
            delta = DELTA0 if not delta else delta * KAPPA
        return None
