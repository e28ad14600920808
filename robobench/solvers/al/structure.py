"""The pattern-only set-up of the augmented Lagrangian for one NLP, built once per problem.

Everything here depends on the sparsity patterns of the Jacobian and of the Lagrangian's
Hessian, never on a point or a multiplier: the index maps that turn the NLP's triplet values
into the model's dense or CSR matrices (model.py), the pair list of the Gauss-Newton product,
and the quasi-definite augmented systems of the inner Newton solver and of the KKT Newton
acceleration with their fill-reducing ordering and elimination tree (augmented.py, qdldl's
symbolic factorization). ``ALSolver.prepare`` builds it in the harness's driver, ahead of the
runs and outside their timers, as the CasADi adapters build their ``nlpsol`` there; a solve
without ``prepare`` builds it itself, inside its timer. Cart-pole N = 10 / 25 in a freshly
forked worker: this set-up was 3-6 ms of a 27-37 ms solve.

The systems are reused by every solve on the NLP: each ``AugmentedSystem.matrix`` call
overwrites all values and every factorization is redone before it is used, so no state of
one solve reaches the next. The inner solver and the acceleration each get their own, since
the inner solver keeps its factorization for a second-order correction across a probe.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from robobench.nlp import NLP
from robobench.solvers.al.augmented import AugmentedSystem

#: problems up to this many variables use dense numpy Jacobians and Hessians: for the small
#: inverse-geometry problems a 15x15 matvec costs a microsecond, a scipy.sparse one ten.
DENSE_MAX_N = 150

#: the roles of the augmented systems (one each): the inner Newton solver's, the KKT Newton's
ROLES = ("inner", "kkt")
#: structures kept by ``prepare`` (a suite prepares each problem before its runs)
CACHE_SIZE = 4
_CACHE: OrderedDict[tuple[int, int, int, int, bool], ALStructure] = OrderedDict()


def _key(nlp: NLP, dense: bool) -> tuple[int, int, int, int, bool]:
    return (id(nlp.jac_rows), id(nlp.jac_cols), id(nlp.hess_rows), id(nlp.hess_cols), dense)


def prepared(nlp: NLP, newton_inner: bool, kkt: bool) -> ALStructure:
    """Build (or find) the structure of ``nlp`` and everything its solves will use, and keep
    it for :func:`cached`. Copies of an NLP (``NLP.copy``, ``disturb``) share its pattern
    arrays and so its structure."""
    dense = nlp.n <= DENSE_MAX_N
    got = cached(nlp, dense)
    if got is None:
        got = ALStructure(nlp, dense)
        _CACHE[_key(nlp, dense)] = got
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    got.prepare(newton_inner, kkt)
    return got


def cached(nlp: NLP, dense: bool) -> ALStructure | None:
    """The kept structure of ``nlp``'s patterns, or None."""
    got = _CACHE.get(_key(nlp, dense))
    return got if got is not None and got.matches(nlp, dense) else None


class ALStructure:
    """Index maps and symbolic factorizations of one NLP's patterns (module docstring)."""

    def __init__(self, nlp: NLP, dense: bool | None = None):
        n = self.n = nlp.n
        self.m = nlp.m
        self.dense = (n <= DENSE_MAX_N) if dense is None else bool(dense)
        jr, jc = self.jac_rows, self.jac_cols = nlp.jac_rows, nlp.jac_cols
        hr, hc = self.hess_rows, self.hess_cols = nlp.hess_rows, nlp.hess_cols
        off = hr != hc
        self.hoff = np.flatnonzero(off)
        self.jflat = self.hflat = None
        self.gn: RowPairs | None = None
        self.jpat = self.hpat = None
        if self.dense:
            # flat positions: one 1-D scatter per evaluation instead of 2-D fancy indexing
            self.jflat = jr * n + jc
            self.hflat = np.concatenate([hr * n + hc, (hc * n + hr)[off]])
            self.gn = RowPairs.if_cheaper(jr, jc, n, nlp.m)
        else:
            self.jpat = Pattern(jr, jc, (nlp.m, n))
            # full symmetric Hessian from the lower triangle: values v -> concat(v, v[off])
            self.hpat = Pattern(np.concatenate([hr, hc[off]]), np.concatenate([hc, hr[off]]),
                                (n, n))
        self._systems: dict[str, AugmentedSystem] = {}

    def matches(self, nlp: NLP, dense: bool) -> bool:
        """Built from these very pattern arrays (the NLP itself or a copy of it)."""
        return self.dense == dense and nlp.jac_rows is self.jac_rows and \
            nlp.jac_cols is self.jac_cols and nlp.hess_rows is self.hess_rows and \
            nlp.hess_cols is self.hess_cols

    def augmented(self, role: str) -> AugmentedSystem:
        """The augmented system of ``role`` (ROLES), built and analysed on first use."""
        if role not in ROLES:
            raise ValueError(f"unknown augmented-system role {role!r} (one of {ROLES})")
        aug = self._systems.get(role)
        if aug is None:
            aug = AugmentedSystem(self.n, self.m, self.hess_rows, self.hess_cols,
                                  self.jac_rows, self.jac_cols)
            aug.analyse()
            self._systems[role] = aug
        return aug

    def prepare(self, newton_inner: bool, kkt: bool) -> None:
        """Build now what the solves will ask for: the acceleration's system when the run
        uses it (``outer.accelerates``), the inner solver's on sparse models with the newton
        inner solver."""
        if not self.m:
            return
        if kkt:
            self.augmented("kkt")
        if newton_inner and not self.dense:
            self.augmented("inner")


class Pattern:
    """Precomputed CSR structure of a fixed triplet pattern: values -> csr in one permutation,
    instead of a COO->CSR conversion (sort) at every point."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
        order = np.lexsort((cols, rows))
        self.perm = order
        self.indices = cols[order].astype(np.int32)
        counts = np.bincount(rows, minlength=shape[0])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.shape = shape

    def csr(self, values: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((values[self.perm], self.indices, self.indptr), shape=self.shape)


class RowPairs:
    """``J_A' J_A`` of a sparse-patterned Jacobian into a dense matrix, from the products of
    the nonzeros that share a row: ``sum_i nnz_i^2`` multiplications instead of the dense
    product's ``m n^2`` (cart-pole N = 10: 2 500 against 10^6). Built only where that is at
    least 8x fewer (``if_cheaper``): a dense Jacobian would give ``m n^2`` pairs."""

    @classmethod
    def if_cheaper(cls, jr: np.ndarray, jc: np.ndarray, n: int, m: int) -> RowPairs | None:
        counts = np.bincount(jr, minlength=m)
        size = int(counts @ counts)
        return cls(jr, jc, n) if m and size * 8 < m * n * n else None

    def __init__(self, jr: np.ndarray, jc: np.ndarray, n: int):
        order = np.argsort(jr, kind="stable")
        rows = jr[order]
        counts = np.bincount(rows, minlength=int(rows.max(initial=-1)) + 1)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        reps = counts[rows]  # each nonzero pairs with every nonzero of its row
        self.size = int(reps.sum())
        a = np.repeat(np.arange(rows.size), reps)
        first = np.repeat(np.cumsum(reps) - reps, reps)
        b = start[np.repeat(rows, reps)] + (np.arange(self.size) - first)
        self.a, self.b = order[a], order[b]  # entry indices into the Jacobian's values
        self.row = jr[self.a]
        flat = jc[self.a] * n + jc[self.b]
        self.pos, self.inv = np.unique(flat, return_inverse=True)
        self.n = n

    def add_to(self, H: np.ndarray, jv: np.ndarray, active: np.ndarray, mu: float) -> None:
        """``H += mu J_A'J_A`` in place (H dense n x n, C-contiguous)."""
        w = jv[self.a] * jv[self.b]
        if not active.all():
            w = w * active[self.row]
        H.reshape(-1)[self.pos] += mu * np.bincount(self.inv, weights=w,
                                                    minlength=self.pos.size)
