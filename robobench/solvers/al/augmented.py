"""The Newton system of the AL subproblem as a sparse quasi-definite augmented system.

Newton's step on the face of ``phi`` (model.py) solves ``(H_FF + delta I + mu J_AF'J_AF) d_F =
-g_F``, with ``H`` the Hessian of the Lagrangian at a multiplier estimate, ``J_A`` the rows whose
slack is at a bound and ``F`` the free variables. Forming ``mu J'J`` squares the conditioning
and fills the matrix in; the equivalent augmented system::

    [ H_FF + delta I    J_AF'   ] [ d_F ]   [ -g_F ]
    [ J_AF            -1/mu I   ] [ v   ] = [   0  ]          (v = mu J_AF d_F)

is sparse and *quasi-definite* when ``H_FF + delta I`` is positive definite, so that an
``LDL'`` factorization without pivoting exists for every symmetric ordering (Vanderbei 1995)
and its pivots give the inertia (Sylvester): ``n`` positive and ``m`` negative pivots iff the
reduced matrix ``H_FF + delta I + mu J_AF'J_AF`` is positive definite (Gould 1985). This is the
system interior-point codes factorize, with the same inertia correction (Wächter & Biegler
2006, section 3.1): ``delta`` is raised until the inertia is right.

The pattern is fixed for the whole solve: a fixed variable keeps its row and column with zero
values and a unit diagonal, an inactive row keeps its Jacobian entries as zeros and a diagonal
of -1. The fill-reducing ordering (AMD) and the elimination tree are therefore computed once
(qdldl's symbolic factorization), and each inner iteration, and each trial ``delta``, costs one
numeric factorization (``qdldl.Solver.update``).
"""

from __future__ import annotations

import numpy as np
import qdldl
import scipy.sparse as sp

#: iterative refinement stops once the residual is below this fraction of the right-hand side
REFINE_TOL = 1e-12


class AugmentedSystem:
    """Fixed-pattern upper triangle of ``K(delta)`` (module docstring) and its LDL' factor."""

    def __init__(self, n: int, m: int, hess_rows: np.ndarray, hess_cols: np.ndarray,
                 jac_rows: np.ndarray, jac_cols: np.ndarray):
        self.n, self.m = n, m
        size = n + m
        self._hr, self._hc = hess_rows, hess_cols
        self._jr, self._jc = jac_rows, jac_cols
        ar_m = np.arange(m)
        # upper triangle (row <= col): the Hessian's lower triangle transposed, J' in the
        # upper right block, and both diagonals; a diagonal entry that the Hessian already
        # has is not repeated (its shift is added in place), so every entry has one source
        hdiag = np.zeros(n, bool)
        hdiag[hess_rows[hess_rows == hess_cols]] = True
        self._xdiag_new = np.flatnonzero(~hdiag)
        rows = np.concatenate([np.minimum(hess_rows, hess_cols), jac_cols,
                               self._xdiag_new, n + ar_m])
        cols = np.concatenate([np.maximum(hess_rows, hess_cols), n + jac_rows,
                               self._xdiag_new, n + ar_m])
        key = cols.astype(np.int64) * size + rows  # CSC order: by column, then row
        order = np.argsort(key, kind="stable")
        skey = key[order]
        if np.any(skey[1:] == skey[:-1]):
            raise ValueError("duplicate entries in the Hessian or Jacobian pattern")
        self._order = order
        self._indices = (skey % size).astype(np.int32)
        self._indptr = np.searchsorted(skey // size, np.arange(size + 1)).astype(np.int32)
        # positions of the x diagonal in the CSC data (for the shift)
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        nh, nj = hess_rows.size, jac_rows.size
        diag_src = np.empty(n, np.int64)
        hd = np.flatnonzero(hess_rows == hess_cols)
        diag_src[hess_rows[hd]] = hd
        diag_src[self._xdiag_new] = nh + nj + np.arange(self._xdiag_new.size)
        self._xdiag_pos = inv[diag_src]
        self._diag_pos = np.concatenate([self._xdiag_pos, inv[nh + nj + self._xdiag_new.size
                                                              + np.arange(m)]])
        self._size = size
        #: the column of every stored entry (the CSC data's own rows are ``_indices``)
        self._cols = np.repeat(np.arange(size, dtype=np.int32), np.diff(self._indptr))
        #: one matrix object whose values each ``matrix`` call overwrites: building a
        #: scipy.sparse matrix (format checks, index dtypes) costs more than its numbers
        self._K: sp.csc_matrix | None = None
        self._solver: qdldl.Solver | None = None
        #: numeric factorizations done (inertia corrections included)
        self.factorizations = 0

    def matrix(self, hv: np.ndarray, jv: np.ndarray, free: np.ndarray, active: np.ndarray,
               mu: float, delta: float) -> sp.csc_matrix:
        """``K(delta)`` (upper triangle, CSC, explicit zeros kept) for Hessian values ``hv``,
        Jacobian values ``jv``, free variables ``free`` and active rows ``active``."""
        all_free = bool(free.all())
        if not all_free:
            ff = free.astype(float)
            hv = hv * (ff[self._hr] * ff[self._hc])
            jv = jv * ff[self._jc]
        if not active.all():
            jv = jv * active[self._jr]
        vals = np.concatenate([hv, jv, np.zeros(self._xdiag_new.size),
                               np.where(active, -1.0 / mu, -1.0)])
        data = vals[self._order]
        shift = np.full(self.n, delta) if all_free else np.where(free, delta, 0.0)
        data[self._xdiag_pos] += shift
        if not all_free:  # a fixed variable's row and column: zeros and a unit diagonal
            data[self._xdiag_pos[~free]] = 1.0
        if self._K is None:
            self._K = sp.csc_matrix((data, self._indices, self._indptr),
                                    shape=(self._size, self._size))
        else:
            self._K.data[:] = data
        return self._K

    def analyse(self) -> None:
        """The symbolic factorization (AMD ordering, elimination tree) now, on the pattern
        with a unit diagonal in the x block and -1 in the constraint block (quasi-definite, so
        the LDL' exists): later factorizations of any values are numeric only."""
        n, m = self.n, self.m
        K = self.matrix(np.zeros(self._hr.size), np.zeros(self._jr.size), np.ones(n, bool),
                        np.ones(m, bool), 1.0, 1.0)
        self.factorize(K)
        self.factorizations = 0

    def factorize(self, K: sp.csc_matrix) -> bool:
        """LDL' of K; True iff it exists with the inertia (n, m, 0) of a quasi-definite
        matrix whose (1,1) block is positive definite."""
        self.factorizations += 1
        try:
            if self._solver is None:
                self._solver = qdldl.Solver(K, upper=True)
            else:
                self._solver.update(K, upper=True)
        except (RuntimeError, ValueError):  # a zero pivot
            self._solver = None
            return False
        d = self._solver.factors()[1]
        if not np.all(np.isfinite(d)):
            return False
        return int(np.count_nonzero(d > 0)) == self.n and \
            int(np.count_nonzero(d < 0)) == self.m

    def solve(self, K: sp.csc_matrix, rhs: np.ndarray, shift: np.ndarray | None = None,
              refine: int = 2) -> np.ndarray:
        """``(K - diag(shift))^-1 rhs`` from the factorization of K, by iterative refinement
        on ``K - diag(shift)``. ``shift`` is the tiny regularization that keeps the LDL'
        without pivoting away from exact zero pivots (a free variable without curvature of
        its own, ordered before its constraints); refinement removes its effect, and it
        also recovers the digits that the ``-1/mu`` block costs at large mu."""
        assert self._solver is not None
        z = self._solver.solve(rhs)
        diag = K.data[self._diag_pos]
        scale = float(np.abs(rhs).max(initial=0.0))
        for _ in range(refine):
            res = rhs - self._sym_matvec(K.data, diag, z)
            if shift is not None:
                res += shift * z
            if not float(np.abs(res).max(initial=0.0)) > REFINE_TOL * scale:
                break
            z = z + self._solver.solve(res)
        return z

    def _sym_matvec(self, data: np.ndarray, diag: np.ndarray, z: np.ndarray) -> np.ndarray:
        """K z for the symmetric K stored as its upper triangle (values ``data``) with
        diagonal ``diag``: both triangles summed over the stored entries."""
        rows, cols, size = self._indices, self._cols, self._size
        return (np.bincount(rows, weights=data * z[cols], minlength=size)
                + np.bincount(cols, weights=data * z[rows], minlength=size) - diag * z)
