"""``newton``: projected Newton with inertia-corrected factorizations and a projected search.

Bertsekas' projected Newton method ("Projected Newton methods for optimization problems with
simple constraints", SIAM J. Control Optim. 20, 1982) on ``min phi(x)`` over the box, with the
Newton system of each iteration solved exactly:

1. *epsilon-active set*: a variable within ``eps = min(EPS0, ||x - P(x - g)||_inf)`` of a bound
   whose gradient pushes it out of the box is *binding* and moves to ``P(x - g)``; the
   others are free.
2. *Newton step on the free variables* from where the binding ones land, as L-BFGS-B's
   subspace minimization starts from its Cauchy point: ``(B_FF + delta I) d_F = -g_F -
   B_FB d_B`` (``_coupled_step``; Bertsekas' own step, without ``B_FB d_B``, when that is no
   descent direction), with ``B`` the
   generalized Hessian of phi, whose curvature term uses the primal-dual multiplier estimate
   (``hessian=pd``, model.py ``linearized_multipliers``) or the primal one. For sparse models
   the system is the quasi-definite augmented system of augmented.py, factorized by LDL' on a
   pattern fixed for the whole solve (one symbolic analysis, AMD ordering); for dense models
   (``n <= DENSE_MAX_N``) a LAPACK Cholesky of the reduced matrix. ``delta`` is the inertia
   correction of interior-point codes (Wächter & Biegler 2006, section 3.1): 0 when the
   matrix is positive definite, else the smallest of ``delta_last/3, x8, ...`` that makes it
   so, remembered between iterations. No trust region: the step is exact, and the conditioning
   of ``mu J'J`` never enters (the augmented system carries ``-1/mu`` instead).
3. *Projected Armijo search* along ``P(x + a d)``, ``a = 1, 1/2, ...``, on phi (its decrease
   summed term by term, model.py ``reduction``), with a second-order correction of the full
   step from the same factorization (``_soc``). When phi's decrease is at round-off level the
   step is judged by the projected gradient (Conn, Gould & Toint 2000, section 17.4). A step
   that had to be cut hard raises a Levenberg-Marquardt floor of ``delta`` (``_adapt``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from functools import partial

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from robobench.solvers.al.augmented import AugmentedSystem
from robobench.solvers.al.inner import InnerSolver, InnerStats, IterCallback
from robobench.solvers.al.kkt_newton import START_RESIDUAL
from robobench.solvers.al.model import ALModel


class NewtonInner(InnerSolver):
    """Projected Newton, exact regularized steps, projected Armijo search (module docstring)."""

    name = "newton"
    #: largest epsilon of the epsilon-active set
    EPS0 = 1e-3
    #: Armijo constant, backtracking factor and cap of the projected search
    ARMIJO, BACKTRACK, MAX_LS = 1e-4, 0.5, 30
    #: inertia correction (Wächter & Biegler 2006, section 3.1): first trial, growth factors
    #: (first time / later), decrease of the remembered value, and the cap
    DELTA0, KAPPA_FIRST, KAPPA, KAPPA_DOWN, DELTA_MAX = 1e-4, 100.0, 8.0, 1.0 / 3.0, 1e40
    #: Levenberg-Marquardt: backtracks that raise the floor, and its factor
    LM_CUTS, LM_UP = 3, 10.0
    #: regularization of the "unregularized" factorization (augmented.py ``solve``)
    DELTA_TINY = 1e-9
    #: active-set rounds that add the rows a step would switch on (``_across_kinks``)
    KINK_ROUNDS = 5
    #: the free variables' step answers the binding variables' move (``solve``)
    COUPLED = True
    #: a trial whose predicted decrease is below this many round-off units of phi is judged
    #: by the projected gradient: backtracking further only spends evaluations on noise
    NOISE_FACTOR = 100.0
    #: consecutive round-off-level iterations without progress before the solve stalls
    MAX_NOISE = 5
    #: slow convergence, which calls the outer loop's KKT Newton probe: the projected
    #: gradient fell by less than PROBE_RATE over the last PROBE_WINDOW iterations; probes
    #: at least PROBE_GAP iterations apart
    PROBE_RATE, PROBE_WINDOW, PROBE_GAP = 0.25, 3, 8
    #: ... and once when the projected gradient first falls below the residual from which
    #: an attempt starts at all (cart-pole N = 10/25/50/100: 32/25/28/32 -> 29/23/27/26
    #: gradients; the slow-convergence test alone waits out PROBE_GAP iterations of
    #: pg halving per step)
    PROBE_BELOW = START_RESIDUAL

    def __init__(self, model: ALModel, hessian: str = "pd"):
        super().__init__(model)
        self.pd = hessian == "pd"
        self.gn = hessian == "gn"
        self.y_h: np.ndarray | None = None
        self.delta_last = 0.0
        self.factorizations = 0
        self.regularized = 0
        self.soc_steps = 0
        #: rows added to a step's model by ``_across_kinks``
        self.kink_rows = 0
        #: iterations whose coupled step was no descent direction (``solve``)
        self.uncoupled = 0
        #: Levenberg-Marquardt floor of the regularization, raised when the search has to
        #: cut the step hard and lowered when full steps pass
        self.lm = 0.0
        self._solve = None
        self._l, self._u = model.lbx, model.ubx
        self._aug: AugmentedSystem | None = None
        #: the outer loop's KKT Newton probe (kkt_newton.py): called with x when this solve
        #: converges slowly; a True return ends the solve with status "accelerated"
        self.probe: Callable[[np.ndarray], bool] | None = None
        if not model.dense and model.m:
            self._aug = model.structure.augmented("inner")

    # ---------------------------------------------------------------- Newton step
    def _deltas(self) -> Iterator[float]:
        """Trial regularizations: none (``DELTA_TINY``, removed by iterative refinement) or
        the Levenberg-Marquardt floor ``lm``, then the inertia-correction sequence."""
        if self.lm > 0.0:
            yield self.lm
            delta = self.lm * self.KAPPA
            while delta <= self.DELTA_MAX:
                yield delta
                delta *= self.KAPPA
            return
        yield 0.0
        delta = max(self.DELTA0, self.KAPPA_DOWN * self.delta_last) if self.delta_last else \
            self.DELTA0
        kappa = self.KAPPA if self.delta_last else self.KAPPA_FIRST
        while delta <= self.DELTA_MAX:
            yield delta
            delta *= kappa

    def _step(self, x: np.ndarray, g: np.ndarray, free: np.ndarray,
              d_bind: np.ndarray) -> np.ndarray | None:
        """Regularized Newton step on the free variables from the point where the binding
        ones have moved by ``d_bind`` (zero on the free ones), or None; the step returned
        is the whole move, ``d_bind`` included. Keeps the factorization in ``self._solve``
        for the second-order correction."""
        model = self.model
        y = self.y_h if self.pd else (model.lam if self.gn else None)
        self._solve = None
        coupled = bool(np.any(d_bind))
        if self._aug is not None:
            hv, jv, active = model.kkt_values(x, y)
            bx, bc = -g, np.zeros(model.m)
            if coupled:
                bx = -g - model.hess_values_times(hv, d_bind)
                bc = -model.jac_times(x, d_bind)
            for delta in self._deltas():
                K = self._aug.matrix(hv, jv, free, active, model.mu, delta or self.DELTA_TINY)
                self.factorizations += 1
                if self._aug.factorize(K):
                    self._remember(delta)
                    shift = None if delta else \
                        np.concatenate([free * self.DELTA_TINY, np.zeros(model.m)])
                    self._solve = partial(self._sparse_solve, K, shift, free, active)
                    d = self._solve(bx, bc) + d_bind
                    return self._across_kinks(x, bx, bc, d, d_bind, hv, jv, free, active,
                                              delta, shift)
            return None
        idx = np.flatnonzero(free)
        if idx.size == 0:
            return d_bind.copy()
        B = model.hess(x, y)
        bx = -g - B @ d_bind if coupled else -g
        if idx.size == model.n:
            Bf = B if isinstance(B, np.ndarray) else B.toarray()
        else:
            Bf = B[np.ix_(idx, idx)] if isinstance(B, np.ndarray) else B[idx][:, idx].toarray()
        diag = None
        for delta in self._deltas():
            self.factorizations += 1
            # dpotrf copies its input (overwrite_a=0): the shift goes on the diagonal of a
            # copy, and B (cached by the model) is left as it was
            Bd = Bf
            if delta:
                diag = np.diag(Bf).copy() if diag is None else diag
                Bd = Bf.copy()
                np.fill_diagonal(Bd, diag + delta)
            L, info = dpotrf(Bd, lower=1, clean=0)
            if info == 0:
                self._solve = partial(self._dense_solve, L, idx, x)
                d = self._solve(bx, np.zeros(model.m)) + d_bind
                if np.all(np.isfinite(d)):
                    self._remember(delta)
                    return d
        self._solve = None
        return None

    def _across_kinks(self, x: np.ndarray, bx: np.ndarray, bc: np.ndarray, d: np.ndarray,
                      d_bind: np.ndarray, hv: np.ndarray, jv: np.ndarray, free: np.ndarray,
                      active: np.ndarray, delta: float, shift: np.ndarray | None
                      ) -> np.ndarray:
        """The Newton step with the rows it would switch on in its model (``KINK_ROUNDS``
        primal-dual active-set rounds on the augmented system).

        phi is piecewise: an inequality row whose slack is inside its bounds contributes a
        constant, and once ``c - lam/mu`` crosses a bound (the magic step's kink) it
        contributes ``mu/2 (c - b)^2 - lam (c - b)``. The generalized Hessian at x sees only
        the rows active at x, so a step that pushes inactive rows across their kinks is
        trusted where phi rises steeply: on quadruped-walk (N = 20, mu = 1e5) the full step
        raised phi by 1.5 although the model predicted a decrease of 0.05, all of it from
        86 friction rows of swing feet (|f_t| <= f_n with f_n ~ 0, pinched) switching on;
        the search then halved the step 23 times and raised the Levenberg-Marquardt floor
        to 1e3-1e10 for the rest of the solve (docs/al.md section 3). A row whose linearized
        value ``c + J d`` crosses its kink enters the model as ``mu/2 (J_i d - tau_i)^2``
        with ``tau_i = b_i + lam_i/mu - c_i`` (its active piece, exact for the linearized
        row): in the augmented system the row turns active with right-hand side ``tau_i``.
        Rows only join (no cycling); the inertia cannot change (the added terms are
        positive semidefinite), so the regularization ``delta`` stays. ``(bx, bc)`` is the
        right-hand side of the step without the added rows (``d_bind`` moved out of it)."""
        model = self.model
        if not self.KINK_ROUNDS or not model.m or self._aug is None:
            return d
        c = model.constraint_values(x)
        tau = np.zeros(model.m)
        for _ in range(self.KINK_ROUNDS):
            _, s = model.linearized_rows(x, d)
            on = ~active & ((s <= model.lbg) | (s >= model.ubg))
            if not on.any():
                break
            tau[on] = (s + model.lam / model.mu - c)[on]  # s is the bound b_i there
            grown = active | on
            K = self._aug.matrix(hv, jv, free, grown, model.mu, delta or self.DELTA_TINY)
            self.factorizations += 1
            if not self._aug.factorize(K):  # not expected (see above): back to the last
                K = self._aug.matrix(hv, jv, free, active, model.mu,  # step's matrix
                                     delta or self.DELTA_TINY)
                self.factorizations += 1
                self._aug.factorize(K)
                break
            active = grown
            self.kink_rows += int(on.sum())
            self._solve = partial(self._sparse_solve, K, shift, free, active)
            d = self._solve(bx, bc + tau) + d_bind
        return d

    def _sparse_solve(self, K: object, shift: np.ndarray | None, free: np.ndarray,
                      active: np.ndarray, bx: np.ndarray, bc: np.ndarray) -> np.ndarray:
        """Step for the right-hand side ``(bx, bc)`` of the augmented system."""
        assert self._aug is not None
        rhs = np.concatenate([np.where(free, bx, 0.0), bc * active])
        return self._aug.solve(K, rhs, shift)[:self.model.n] * free

    def _dense_solve(self, L: np.ndarray, idx: np.ndarray, x: np.ndarray, bx: np.ndarray,
                     bc: np.ndarray) -> np.ndarray:
        """The same for the dense reduced matrix: ``B_FF d = bx + mu J_A' bc``."""
        model = self.model
        b = bx
        if model.m and np.any(bc):
            J = model.derivatives(x)[1]
            act = model.active_rows_at(x)
            b = bx + model.mu * (J.T @ (bc * act))
        out = np.zeros(model.n)
        out[idx] = dpotrs(L, b[idx], lower=1)[0]
        return out

    def _soc(self, x: np.ndarray, xt: np.ndarray) -> np.ndarray | None:
        """Second-order correction (as in SQP and interior-point codes, e.g. Wächter &
        Biegler 2006, section 2.4): the step that removes the constraints' nonlinear part
        ``c(x+s) - c(x) - J s`` from the full step ``s``, from the same factorization. Without
        it a large penalty cuts every step along the curved constraint manifold to a length
        of about ``mu^-1/2`` (the Maratos effect of the quadratic penalty)."""
        if self._solve is None or not self.model.m:
            return None
        model = self.model
        s = xt - x
        nonlin = model.constraint_values(xt) - model.constraint_values(x) - model.jac_times(x, s)
        return self._solve(np.zeros(model.n), -nonlin)

    def _remember(self, delta: float) -> None:
        if delta > 0:
            self.regularized += 1
        self.delta_last = delta

    def _adapt(self, backtracks: int) -> None:
        """Levenberg-Marquardt control of the step length through ``lm``: a step that the
        search had to halve ``LM_CUTS`` times or more means the model is trusted far beyond
        where phi follows it (the Gauss-Newton curvature misses ``mu r_i Hess c_i``): raise
        the floor of ``delta`` x10; a full step lowers it /10, down to 0. Measured on
        cart-pole N = 100: 823 inner iterations at mu = 1e4 with ~10 evaluations per search,
        68 with ~2."""
        if backtracks >= self.LM_CUTS:
            self.lm = max(self.LM_UP * self.lm, self.DELTA0)
        elif backtracks <= 1:
            self.lm = self.lm / self.LM_UP if self.lm > self.DELTA0 else 0.0

    def _coupled_step(self, x: np.ndarray, g: np.ndarray, binding: np.ndarray
                      ) -> np.ndarray | None:
        """The Newton step of the free variables from the point where the binding ones have
        moved to ``P(x - g)``, as L-BFGS-B's subspace minimization starts from its Cauchy
        point (Byrd, Lu, Nocedal & Zhu 1995): ``B_FF d_F = -g_F - B_FB d_B``; or None when
        there is nothing to couple or the result is no descent direction.

        Bertsekas' step leaves ``d_F`` blind to ``d_B``. A binding variable has a small
        gradient but, through the rows at ``mu`` it enters, a large curvature: on
        quadruped-walk (N = 20, mu = 1e5) moving 31 of them by at most 4.4e-4 onto their
        bounds, with the free variables held, raised phi by 2.8e-2 while the whole model
        predicted a decrease of 3.8e-4, and the search halved the step ~10 times."""
        l, u = self._l, self._u
        d_bind = np.where(binding, np.minimum(np.maximum(x - g, l), u) - x, 0.0)
        if not self.COUPLED or not np.any(d_bind):
            return None
        d = self._step(x, g, ~binding, d_bind)
        if d is not None and float(g @ (np.minimum(np.maximum(x + d, l), u) - x)) >= 0.0:
            self.uncoupled += 1
            return None
        return d

    # ---------------------------------------------------------------- search
    def _search(self, x: np.ndarray, g: np.ndarray, d: np.ndarray, phi: float, pgn: float,
                soc: bool = True) -> tuple[np.ndarray | None, bool]:
        """Projected Armijo search along P(x + a d): (accepted point or None, round-off)."""
        model = self.model
        l, u = self._l, self._u
        tiny = 10.0 * np.finfo(float).eps * max(1.0, abs(phi))
        a = 1.0
        for k in range(self.MAX_LS):
            xt = np.minimum(np.maximum(x + a * d, l), u)
            s = xt - x
            gs = float(g @ s)
            if gs < 0.0:
                ared = model.reduction(x, xt)
                if ared >= -self.ARMIJO * gs and ared > 0:
                    self._adapt(k)
                    return xt, False
                if k == 0 and soc:
                    d2 = self._soc(x, xt)
                    if d2 is not None:
                        xs = np.minimum(np.maximum(xt + d2, l), u)
                        ared = model.reduction(x, xs)
                        if ared >= -self.ARMIJO * gs and ared > 0:
                            self.soc_steps += 1
                            return xs, False
                if -gs <= self.NOISE_FACTOR * tiny:
                    # round-off level (the decrease the model predicts is below phi's
                    # resolution): accept a step that reduces the projected gradient
                    pgt = float(np.abs(model.pg_vector(xt, model.grad(xt))).max())
                    return (xt if pgt < pgn else None), True
            elif not np.any(s):
                return None, False
            a *= self.BACKTRACK
        return None, False

    # ---------------------------------------------------------------- driver
    def solve(self, x: np.ndarray, omega: float, max_iter: int, deadline: float,
              on_iter: IterCallback) -> tuple[np.ndarray, InnerStats]:
        model = self.model
        l, u = self._l, self._u
        phi, g = model.obj_grad(x)
        pgn = _amax(model.pg_vector(x, g))
        self.lm = 0.0  # a new subproblem (lam, mu): the floor is learned again
        it = noise = 0
        history = [pgn]
        last_probe = 0
        status = "max_inner"
        while True:
            if pgn <= omega:
                status = "converged"
                break
            if it >= max_iter:
                break
            if time.perf_counter() > deadline:
                status = "time_limit"
                break
            it += 1
            eps = min(self.EPS0, pgn)
            binding = ((x - l <= eps) & (g > 0)) | ((u - x <= eps) & (g < 0))
            d = self._coupled_step(x, g, binding)
            if d is None:  # the uncoupled step (Bertsekas' own), descent by construction
                d = self._step(x, g, ~binding, np.zeros(model.n))
                if d is None:
                    d = -g  # no factorization: a projected gradient step
                d[binding] = -g[binding]
            xt, roundoff = self._search(x, g, d, phi, pgn)
            if xt is None and d is not None:
                xt, roundoff = self._search(x, g, -g, phi, pgn, False)  # steepest descent fallback
            if xt is None:
                on_iter(x, pgn)
                status = "stalled"
                break
            if self.pd:
                self.y_h = model.linearized_multipliers(x, xt - x)
            pg_old = pgn
            x = xt
            phi, g = model.obj_grad(x)
            pgn = _amax(model.pg_vector(x, g))
            noise = noise + 1 if roundoff and pgn > 0.9 * pg_old else 0
            on_iter(x, pgn)
            history.append(pgn)
            slow = it - last_probe >= self.PROBE_GAP and len(history) > self.PROBE_WINDOW \
                and pgn > self.PROBE_RATE * history[-1 - self.PROBE_WINDOW]
            entered = pgn <= self.PROBE_BELOW < history[-2]
            if self.probe is not None and pgn > omega and (slow or entered):
                last_probe = it
                if self.probe(x):
                    status = "accelerated"
                    break
            if noise >= self.MAX_NOISE and pgn > omega:
                status = "stalled"
                break
        return x, InnerStats(status, it, 0, pgn)


def _amax(v: np.ndarray) -> float:
    return float(np.abs(v).max()) if v.size else 0.0
