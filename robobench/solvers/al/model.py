"""The augmented Lagrangian of an NLP, with slacks eliminated by the magic step.

Every row of ``g`` gets a slack ``s`` with ``lbg <= s <= ubg`` (equality rows: ``s`` is fixed at
``lbg == ubg``, so "equalities stay as they are"), and the AL function is::

    L_A(x, s; lam, mu) = f(x) - lam'(c(x) - s) + mu/2 ||c(x) - s||^2        (c = g)

For fixed ``x``, ``L_A`` is a separable convex quadratic in ``s`` whose minimiser over the box is
the *magic step* ``s*(x) = P_[lbg,ubg](c(x) - lam/mu)`` (Conn, Gould & Toint, LANCELOT, 1992;
Orban's NLP.py ``AugmentedLagrangian``). The inner solvers therefore work on ``x`` only, on::

    phi(x) = L_A(x, s*(x))  =  f - lam'r + mu/2 ||r||^2,     r = c - s*(x),

which is the magic step applied after every trial point: the actual reduction a trust-region
solver measures is the one *after* the magic step. ``phi`` is once continuously differentiable
(``mu/2 dist(c - lam/mu, box)^2`` has a Lipschitz gradient), with::

    grad phi = grad f - J' y,         y = lam - mu r
    Hess phi = Hess f - sum_i y_i Hess c_i + mu J_A' J_A   (generalized Hessian)

where ``A`` are the rows whose slack sits at a bound (all equality rows). For the other rows
``y_i = 0`` exactly, so their curvature vanishes: ``Hess phi`` is the Schur complement of the
(x, s) Hessian of ``L_A`` over the free slacks, i.e. the model a solver on ``z = (x, s)`` would
have after minimising it over the slacks. The projected gradient in ``s`` is zero at ``s*``, so
``||P(z - grad L_A) - z||`` equals the projected gradient of ``phi`` in ``x``.

Row scaling (``set_scaling``, solver option ``scaling=rows``, docs/al.md section 1): the model
can work on ``D c(x)`` with bounds ``D lbg, D ubg``, ``d_i = 1 / max(1, ||J_i(x0)||_inf)``;
:meth:`nlp_multipliers` maps the multipliers back (``lam_g = D lam_g_scaled``).

Evaluations go only through the NLP's counted callbacks and are cached on ``x`` in two slots:
the *anchor* (last point whose gradient was taken: f, c, grad f, J) and the *trial* (last point
where only f and c were evaluated). A trust-region or line-search solver thus never pays twice
for the same point, and a change of ``(lam, mu)`` recomputes only the cheap algebra above
(Percival's ``AugLagModel`` caches ``c(x)`` the same way).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from robobench.nlp import NLP
from robobench.solvers.al.structure import DENSE_MAX_N, ALStructure, cached

__all__ = ["ALModel", "DENSE_MAX_N"]


class _Point:
    """NLP evaluations at one x, plus the (lam, mu)-dependent quantities derived from them."""

    __slots__ = ("x", "key", "f", "c", "gf", "J", "jv", "ver", "s", "r", "phi", "gver", "y",
                 "grad", "hver", "H", "hy", "kver", "kkt", "ky")

    def __init__(self, x: np.ndarray, f: float, c: np.ndarray):
        self.x, self.f, self.c = x, f, c
        self.key = x.tobytes()
        self.gf = self.J = self.jv = None
        self.ver = self.gver = self.hver = self.kver = -1
        self.s = self.r = self.y = self.grad = self.H = self.hy = self.kkt = self.ky = None
        self.phi = 0.0


class ALModel:
    """``phi(x) = L_A(x, s*(x); lam, mu)`` over the box ``lbx <= x <= ubx`` (module docstring).

    ``lam`` is in the AL's own sign (``L_A = f - lam'(c - s) + ...``); the NLP-convention
    multipliers are ``lam_g = -(lam - mu r)``, see :meth:`nlp_multipliers`.
    """

    def __init__(self, nlp: NLP, dense: bool | None = None,
                 structure: ALStructure | None = None):
        self.nlp = nlp
        self.n, self.m = nlp.n, nlp.m
        self.lbx, self.ubx = nlp.lbx.copy(), nlp.ubx.copy()
        self.lbg, self.ubg = nlp.lbg.copy(), nlp.ubg.copy()
        self.dense = (nlp.n <= DENSE_MAX_N) if dense is None else bool(dense)
        self.lam = np.zeros(self.m)
        self.mu = 10.0
        #: row scaling: the model works on D c(x) with bounds D lbg, D ubg (D > 0)
        self.dg = np.ones(self.m)
        #: D != 1 (else the hot paths skip the products); D at the Jacobian's entries
        self._scaled = False
        self._jd = np.ones(len(nlp.jac_rows))
        self._ver = 0
        self._anchor: _Point | None = None
        self._trial: _Point | None = None
        self._jr, self._jc = nlp.jac_rows, nlp.jac_cols
        self._hr, self._hc = nlp.hess_rows, nlp.hess_cols
        if structure is None or not structure.matches(nlp, self.dense):
            structure = cached(nlp, self.dense) or ALStructure(nlp, self.dense)
        #: the pattern-only set-up (index maps, symbolic factorizations), shared by every
        #: solve on this NLP when the solver's ``prepare`` built it
        self.structure = structure
        self._hoff = structure.hoff
        if self.dense:
            self._jflat, self._hflat, self._gn = structure.jflat, structure.hflat, structure.gn
        else:
            self._jpat, self._hpat = structure.jpat, structure.hpat

    def spawn(self) -> ALModel:
        """A fresh model of the same NLP with this one's bounds and row scaling, sharing the
        pattern-only set-up but no multipliers or cached points: a side run (the early
        complementarity end game, end_game.py) changes it without touching this one."""
        other = ALModel(self.nlp, dense=self.dense, structure=self.structure)
        for name in ("lbx", "ubx", "lbg", "ubg", "dg", "_jd"):
            setattr(other, name, getattr(self, name).copy())
        other._scaled = self._scaled
        return other

    # ------------------------------------------------------------------ parameters
    def set_multipliers(self, lam: np.ndarray, mu: float) -> None:
        """New (lam, mu): cached NLP evaluations stay valid, derived quantities are redone."""
        self.lam = np.asarray(lam, float).copy()
        self.mu = float(mu)
        self._ver += 1

    # ------------------------------------------------------------------ evaluations
    def _point(self, x: np.ndarray) -> _Point:
        key = x.tobytes()  # exact match of the bits: a 15-vector compares in 0.2 us
        a = self._anchor
        if a is not None and a.key == key:
            return a
        t = self._trial
        if t is not None and t.key == key:
            return t
        nlp = self.nlp
        f, c = nlp.f(x), (nlp.g(x) if self.m else np.zeros(0))
        if self._scaled:
            c = self.dg * c
        p = _Point(x.copy(), f, c)
        self._trial = p
        return p

    def _derived(self, p: _Point) -> _Point:
        if p.ver != self._ver:
            if self.m:
                s = np.minimum(np.maximum(p.c - self.lam / self.mu, self.lbg), self.ubg)
                r = p.c - s
                p.phi = p.f - float(self.lam @ r) + 0.5 * self.mu * float(r @ r)
            else:
                s = r = p.c
                p.phi = p.f
            p.s, p.r, p.ver = s, r, self._ver
        return p

    def _with_gradient(self, x: np.ndarray) -> _Point:
        p = self._point(x)
        if p.gf is None:
            nlp = self.nlp
            p.gf = nlp.grad(x)
            if self.m:
                jv = nlp.jac_values(x)
                if self._scaled:
                    jv = jv * self._jd
                p.jv = jv
                if self.dense:
                    J = np.zeros(self.m * self.n)
                    J[self._jflat] = jv
                    p.J = J.reshape(self.m, self.n)
                # sparse models build their CSR Jacobian only when asked (``_jac``): the hot
                # products J'y and J d go through the triplets (``_jt_times``, ``_j_times``)
            if p is self._trial:
                self._trial = None
            self._anchor = p
        self._derived(p)
        if p.gver != self._ver:
            if self.m:
                p.y = self.lam - self.mu * p.r
                p.grad = p.gf - self._jt_times(p, p.y)
            else:
                p.y = np.zeros(0)
                p.grad = p.gf
            p.gver = self._ver
        return p

    def derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | sp.csr_matrix,
                                                  np.ndarray]:
        """(grad f, J, c) at x from the cache (counted once)."""
        p = self._with_gradient(x)
        J = self._jac(p) if self.m else np.zeros((0, self.n))
        return p.gf, J, p.c

    def _jac(self, p: _Point) -> np.ndarray | sp.csr_matrix:
        """The Jacobian of a gradient point as a matrix (sparse models: CSR, built once)."""
        if p.J is None:
            p.J = self._jpat.csr(p.jv)
        return p.J

    def _jt_times(self, p: _Point, y: np.ndarray) -> np.ndarray:
        """J' y at a gradient point. Sparse models sum over the Jacobian's triplets: a
        scipy.sparse product first builds a matrix object (format checks, index dtypes), which
        at a few thousand nonzeros costs more than the product itself."""
        if self.dense:
            return p.J.T @ y
        return np.bincount(self._jc, weights=p.jv * y[self._jr], minlength=self.n)

    def _j_times(self, p: _Point, d: np.ndarray) -> np.ndarray:
        """J d at a gradient point (as ``_jt_times``)."""
        if self.dense:
            return p.J @ d
        return np.bincount(self._jr, weights=p.jv * d[self._jc], minlength=self.m)

    def lagrangian_gradient(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``grad f - J'y`` at x (AL sign, scaled rows), from the cached derivatives."""
        p = self._with_gradient(x)
        return p.gf - self._jt_times(p, y) if self.m else p.gf.copy()

    def obj(self, x: np.ndarray) -> float:
        """phi(x): costs one nlp.f and one nlp.g unless x is cached."""
        return self._derived(self._point(x)).phi

    def grad(self, x: np.ndarray) -> np.ndarray:
        """grad phi(x) = grad f - J'(lam - mu r): one nlp.grad and one nlp.jac unless cached."""
        return self._with_gradient(x).grad

    def obj_grad(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        p = self._with_gradient(x)
        return p.phi, p.grad

    def hess(self, x: np.ndarray, y: np.ndarray | None = None) -> np.ndarray | sp.csr_matrix:
        """Generalized Hessian of phi at x (dense array or CSR), once per (x, lam, mu, y).

        ``nlp.hess_values(x, lam_g=-y)`` gives ``Hess f - sum y_i Hess c_i`` (nlp.py's
        Lagrangian is ``f + lam_g'g``; here the AL's multiplier estimate is ``y``), then
        ``mu J_A' J_A`` is added for the rows whose slack is at a bound.

        ``y=None`` uses the primal estimate ``y(x) = lam - mu r(x)`` (the exact generalized
        Hessian of phi); a given ``y`` is an independent (primal-dual) estimate for the
        curvature term, see :meth:`linearized_multipliers`.
        """
        p = self._with_gradient(x)
        ykey = None if y is None else y.tobytes()
        if p.hver == self._ver and getattr(p, "hy", None) == ykey:
            return p.H
        nlp = self.nlp
        if self.m:
            lam_g = -(p.y if y is None else y)
        else:
            lam_g = np.zeros(0)
        hv = (nlp.hess_values(x, lam_g * self.dg, 1.0) if self._scaled else
              nlp.hess_values(x, lam_g, 1.0))
        if self.dense:
            H = np.zeros(self.n * self.n)
            H[self._hflat] = np.concatenate([hv, hv[self._hoff]])
            H = H.reshape(self.n, self.n)
            if self.m:
                act = self.active_rows(p)
                if self._gn is not None:
                    self._gn.add_to(H, p.jv, act, self.mu)
                elif act.all():
                    H += self.mu * (p.J.T @ p.J)
                elif act.any():
                    JA = p.J[act]
                    H += self.mu * (JA.T @ JA)
        else:
            H = self._hpat.csr(np.concatenate([hv, hv[self._hoff]]))
            if self.m:
                act = self.active_rows(p).astype(float)
                JA = sp.diags(act) @ self._jac(p)
                H = (H + self.mu * (JA.T @ JA)).tocsr()
        p.H, p.hver, p.hy = H, self._ver, ykey
        return H

    def kkt_values(self, x: np.ndarray, y: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Hessian-of-the-Lagrangian values at multipliers ``y``, Jacobian values, active
        rows) at x, in the NLP's triplet patterns (scaled rows): what the sparse augmented
        system (augmented.py) is assembled from, without forming ``mu J_A'J_A``.
        ``y=None`` is the primal estimate ``lam - mu r(x)``. One nlp.hess_values call per
        (x, lam, mu, y), as :meth:`hess`: the newton inner solver's fallback to Bertsekas'
        step asks again at the same point. Callers must not modify the arrays."""
        p = self._with_gradient(x)
        ykey = None if y is None else y.tobytes()
        if p.kver == self._ver and p.ky == ykey:
            return p.kkt
        if not self.m:
            kkt = self.nlp.hess_values(x, np.zeros(0), 1.0), np.zeros(0), np.zeros(0, bool)
        else:
            lam_g = -(p.y if y is None else y) * self.dg
            kkt = self.nlp.hess_values(x, lam_g, 1.0), p.jv, self.active_rows(p)
        p.kkt, p.kver, p.ky = kkt, self._ver, ykey
        return kkt

    def hess_values_times(self, hv: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``H v`` for Hessian values ``hv`` in the NLP's (lower-triangle) triplet pattern,
        as :meth:`kkt_values` returns them: both triangles, the diagonal once."""
        hr, hc, off = self._hr, self._hc, self._hoff
        return (np.bincount(hr, weights=hv * v[hc], minlength=self.n)
                + np.bincount(hc[off], weights=hv[off] * v[hr[off]], minlength=self.n))

    def jac_times(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """J(x) d for the (scaled) rows, from the cached Jacobian."""
        return self._j_times(self._with_gradient(x), d)

    def reduction(self, x: np.ndarray, xt: np.ndarray) -> float:
        """``phi(x) - phi(xt)``, summed term by term (``f - f_t - lam'(r - r_t) + mu/2
        (r - r_t)'(r + r_t)``) so that the cancellation of the large penalty terms at large
        ``mu`` does not swamp a small reduction."""
        p, q = self._derived(self._point(x)), self._derived(self._point(xt))
        if not self.m:
            return p.f - q.f
        dr = p.r - q.r
        return (p.f - q.f) - float(self.lam @ dr) + 0.5 * self.mu * float(dr @ (p.r + q.r))

    def linearized_multipliers(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``lam - mu r_lin``: the multiplier estimate at ``x + d`` from the linearized
        constraints ``c + J d`` (after the magic step on them).

        This is the dual iterate of Newton's method on the primal-dual system
        ``grad f - J'y = 0, r(x) + (y - lam)/mu = 0`` (Gould 1986; Armand & Omheni 2017):
        its primal step is Newton's step on phi, but the curvature term of the Hessian uses
        this independent ``y`` instead of ``lam - mu r(x)``, whose error ``mu O(||d||^2)``
        makes the primal model useless for steps longer than ``mu^-1/2``.
        """
        if not self.m:
            return np.zeros(0)
        cl, sl = self.linearized_rows(x, d)
        return self.lam - self.mu * (cl - sl)

    def linearized_rows(self, x: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(c + J d, its slack after the magic step)``: the rows at ``x + d`` as the Newton
        model sees them (a slack at a bound: the row is on its active piece there)."""
        p = self._with_gradient(x)
        cl = p.c + self._j_times(p, d)
        return cl, np.minimum(np.maximum(cl - self.lam / self.mu, self.lbg), self.ubg)

    # ------------------------------------------------------------------ derived measures
    def active_rows(self, p: _Point) -> np.ndarray:
        """Rows whose slack is at a bound (the magic step clipped): they carry curvature."""
        return (p.s <= self.lbg) | (p.s >= self.ubg)

    def active_rows_at(self, x: np.ndarray) -> np.ndarray:
        """:meth:`active_rows` at x (its gradient point)."""
        return self.active_rows(self._with_gradient(x))

    def project(self, v: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(v, self.lbx), self.ubx)

    def pg_vector(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """x - P(x - g): the projected gradient (zero exactly at a box-stationary point)."""
        return x - np.minimum(np.maximum(x - g, self.lbx), self.ubx)

    def pg_norm(self, x: np.ndarray) -> float:
        """||P(x - grad phi) - x||_inf, the inner and outer stopping measure."""
        v = self.pg_vector(x, self.grad(x))
        return float(np.abs(v).max()) if v.size else 0.0

    def f_value(self, x: np.ndarray) -> float:
        return self._point(x).f

    def residual(self, x: np.ndarray) -> np.ndarray:
        """r = c(x) - s*(x) (after the magic step)."""
        return self._derived(self._point(x)).r

    def residual_norm(self, x: np.ndarray) -> float:
        r = self.residual(x)
        return float(np.abs(r).max()) if r.size else 0.0

    def residual_norm_unscaled(self, x: np.ndarray) -> float:
        """||(c - s) / D||_inf: the residual of the NLP's own rows (row scaling undone)."""
        r = self.residual(x)
        return float(np.abs(r / self.dg).max()) if r.size else 0.0

    def _violation(self, x: np.ndarray) -> np.ndarray:
        """c - P_box(c): how far each (scaled) row is outside the model's bounds."""
        c = self._point(x).c
        return c - np.minimum(np.maximum(c, self.lbg), self.ubg)

    def violation_unscaled(self, x: np.ndarray) -> float:
        """max over rows of the distance of c(x) to the model's bounds, row scaling undone:
        the violation of the NLP's own rows (with the TNLP's bounds inside the end game),
        independent of the multipliers, unlike :meth:`residual_norm_unscaled`."""
        v = self._violation(x)
        return float(np.abs(v / self.dg).max()) if v.size else 0.0

    def constraint_values(self, x: np.ndarray) -> np.ndarray:
        return self._point(x).c

    def nlp_multipliers(self, x: np.ndarray, clip: float = 1e20
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers in robobench's convention (L = f + lam_g'g + lam_x'x) at x.

        ``lam_g = -(lam - mu r)``: the first-order update, whose signs are right by
        construction (a slack clipped at its upper bound gives ``lam_g >= 0``, at its lower
        bound ``<= 0``, an interior slack exactly 0). ``lam_x = (x - P(x - grad)) - grad``: the
        part of the gradient the projection absorbed, nonzero only where a bound is active,
        with the sign of that bound; stationarity is then exactly the projected gradient.
        """
        p = self._with_gradient(x)
        lam_g = np.clip(-p.y * self.dg, -clip, clip) if self.m else np.zeros(0)
        lam_x = self.pg_vector(x, p.grad) - p.grad
        return lam_g, lam_x

    def first_order_multipliers(self, x: np.ndarray) -> np.ndarray:
        """``y = lam - mu r(x)`` (AL sign), the first-order multiplier estimate at x."""
        return self._with_gradient(x).y

    def multipliers_from(self, x: np.ndarray, y: np.ndarray, clip: float = 1e20
                         ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`nlp_multipliers` for a given multiplier estimate ``y`` (AL sign) instead of
        ``lam - mu r``: ``lam_g = -D y`` and ``lam_x`` the part of ``grad f - J'y`` that the
        box absorbs (the KKT Newton acceleration's iterate, kkt_newton.py)."""
        gl = self.lagrangian_gradient(x, y)
        return np.clip(-y * self.dg, -clip, clip), self.pg_vector(x, gl) - gl

    def model_multipliers(self, lam_g: np.ndarray) -> np.ndarray:
        """robobench-convention ``lam_g`` (of the unscaled NLP) -> the AL's ``lam`` (scaled)."""
        return -np.asarray(lam_g, float) / self.dg

    def set_scaling(self, x: np.ndarray, mode: str) -> None:
        """Choose the row scaling ``D`` from the Jacobian at ``x`` (counted once: the point
        stays cached, rescaled in place, so the first inner iteration re-evaluates nothing).

        ``rows``: ``d_i = 1 / max(1, ||J_i||_inf)``, equilibrating rows that are steeper
        than 1 (row equilibration, e.g. Gill, Murray & Wright 1981, section 8.7; Curtis & Reid
        1972); rows already at most 1 are kept. ``none``: D = 1.
        """
        if mode == "none" or not self.m:
            return
        p = self._with_gradient(x)
        if self.dense:
            rmax = np.abs(p.J).max(axis=1)
        else:
            rmax = np.zeros(self.m)
            np.maximum.at(rmax, self._jr, np.abs(p.jv))
        d = 1.0 / np.maximum(1.0, rmax)
        if np.all(d == 1.0):
            return
        self.dg, self._jd, self._scaled = d, d[self._jr], True
        self.lbg, self.ubg = self.nlp.lbg * d, self.nlp.ubg * d
        p.c = p.c * d
        p.jv = p.jv * self._jd
        if self.dense:
            p.J = p.J * d[:, None]
        else:
            p.J = None  # rebuilt from the scaled values when asked
        p.ver = p.gver = p.hver = -1
        self._trial = None
        self._ver += 1

    def infeasibility_at(self, x: np.ndarray) -> float:
        """1/2 ||c - P_box(c)||^2: the constraint violation (used by ALGENCAN's mu0 formula)."""
        v = self._violation(x)
        return 0.5 * float(v @ v)
