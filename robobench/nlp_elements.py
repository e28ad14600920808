"""Element-wise derivatives of a problem made of one block repeated at many places.

Why: an optimal-control transcription is one interval's expressions repeated N times. CasADi's
AD of the whole problem (``ca.jacobian``/``ca.hessian`` of one large SX graph) costs seconds at
N = 200, growing with N times the colouring of the whole graph; differentiating one interval once
(a few dozen variables), mapping the derivative Function over the intervals (``Function.map``) and
scattering the local nonzeros into the global sparse matrices costs a fraction of that and gives
the same numbers (the same local expressions). A problem declares such blocks as
:class:`Element` s in ``ProblemDef.elements``; everything they do not cover (``ProblemDef.f_rest``
and the rows and pairs outside every element) is differentiated globally, as before.

The contract an element states (checked by :func:`check_elements` where cheap):

- ``z`` (local variables) are x[idx[i]] on instance i, ``d`` local data with the values
  ``d_values[i]`` (e.g. the interval's start time), ``p`` the problem's parameter symbol;
- the element's cost ``f`` on every instance is part of ``ProblemDef.f``:
  ``f = f_rest + sum_e sum_i f_e(x[idx_e[i]], d_e[i], p)``;
- its rows ``g`` on instance i are the rows ``g_rows[i]`` of ``ProblemDef.g`` and its pairs
  ``(G, H)`` the pairs ``pairs[i]`` of ``comp_G``/``comp_H``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robobench import nlp_jit


@dataclass
class Element:
    """One block of expressions in local symbols, applied at ``count`` places (module docstring)."""

    z: ca.SX
    idx: np.ndarray
    f: ca.SX
    g: ca.SX
    g_rows: np.ndarray
    G: ca.SX
    H: ca.SX
    pairs: np.ndarray
    d: ca.SX
    d_values: np.ndarray

    @property
    def count(self) -> int:
        return int(self.idx.shape[0])

    def mapped(self, p: ca.SX) -> ca.Function:
        """(Z, D, p) -> (f per instance, g, G, H) with one column per instance."""
        fun = ca.Function("element", [self.z, self.d, p], [self.f, self.g, self.G, self.H])
        return fun.map(self.count, "serial")

    def apply(self, x: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """The element's (sum of f, g, G, H) on the global symbols, g/G/H as columns in
        instance order (rows g_rows.reshape(-1), pairs pairs.reshape(-1))."""
        outs = self.mapped(p)(local_matrix(x, self.idx), ca.DM(self.d_values.T), p)
        return (ca.sum2(outs[0]),) + tuple(ca.vec(o) for o in outs[1:])  # type: ignore


def local_matrix(x: ca.SX, idx: np.ndarray) -> ca.SX:
    """The (nz x count) matrix whose column i is x[idx[i]]."""
    count, nz = idx.shape
    if nz == 0:
        return ca.SX(0, count)
    return ca.reshape(x[idx.reshape(-1).tolist()], nz, count)


def make_element(z: ca.SX, idx: np.ndarray, d: ca.SX, d_values: np.ndarray,
                 f: Any, g: Sequence[ca.SX], g_rows: np.ndarray, G: Sequence[ca.SX],
                 H: Sequence[ca.SX], pairs: np.ndarray) -> Element:
    """An Element from lists of local row and pair expressions."""
    def cat(parts: Sequence[ca.SX]) -> ca.SX:
        return ca.vertcat(*parts) if parts else ca.SX(0, 1)

    count = idx.shape[0]
    return Element(z=z, idx=np.asarray(idx, np.int64).reshape(count, -1), f=ca.SX(f),
                   g=cat(g), g_rows=np.asarray(g_rows, np.int64).reshape(count, -1),
                   G=cat(G), H=cat(H), pairs=np.asarray(pairs, np.int64).reshape(count, -1),
                   d=d, d_values=np.asarray(d_values, float).reshape(count, -1))


def _triplet_of(e: ca.SX) -> tuple[np.ndarray, np.ndarray]:
    r, c = e.sparsity().get_triplet()
    return np.asarray(r, np.int64), np.asarray(c, np.int64)


@dataclass
class ElementRows:
    """Where an element's local rows (its g, the pair-side rows, the formulation rows) go in
    the compiled g, per instance: ``rows`` (count x n_local)."""

    expr: ca.SX
    rows: np.ndarray


def element_rows(el: Element, plain: Callable[[int, int], bool], side_row: dict[tuple[int, int],
                 int], form_rows: Callable[[ca.SX, ca.SX], list[ca.SX]], n_comp: int,
                 product_start: int) -> ElementRows:
    """The element's part of the compiled g: its own rows, its pairs' side rows (sides that are
    no plain variable) and its pairs' formulation rows, with their global row indices.

    ``plain(s, K)``: whether side s of pair K became a bound; ``side_row[(s, K)]``: the row of a
    side that did not; ``form_rows(G, H)``: the formulation's row blocks (one per block of
    n_comp rows of the compiled g, from ``product_start``)."""
    parts: list[ca.SX] = [el.g]
    rows = [el.g_rows]
    nc = el.G.numel()
    if nc:
        K0 = el.pairs[0]
        for s_i, side in enumerate((el.G, el.H)):
            for k in range(nc):
                if not plain(s_i, int(K0[k])):
                    parts.append(side[k])
                    rows.append(np.array([[side_row[(s_i, int(K))]] for K in el.pairs[:, k]]))
        for b, block in enumerate(form_rows(el.G, el.H)):
            parts.append(block)
            rows.append(product_start + b * n_comp + el.pairs)
    return ElementRows(ca.vertcat(*parts), np.hstack(rows).astype(np.int64))


def derivative_functions(elements: Sequence[Element], el_rows: Sequence[ElementRows],
                         x: ca.SX, p: ca.SX, eps: ca.SX, f_rest: Any, gfull: ca.SX,
                         G: ca.SX, H: ca.SX) -> dict[str, ca.Function]:
    """The compiled problem's derivative Functions ``grad_f(x, pfull)``, ``jac_g(x, pfull)``,
    ``hess_lag(x, pfull, sigma, lam_g)`` (lower triangle) and ``comp_jac(x, pfull)`` (of G
    and of H), with ``pfull = [p; eps]``.

    Each element is differentiated once in its local symbols and called, mapped over its
    instances, from an MX Function that scatters the local nonzeros into the global patterns
    (no inlining: building stays independent of the size of the whole graph). The rest (rows,
    pairs and cost outside every element) is differentiated globally, as before."""
    n, m, nc_all, np_ = x.numel(), gfull.numel(), G.numel(), p.numel()
    X, PF = ca.MX.sym("x", n), ca.MX.sym("p", np_ + 1)
    SIG, LAM = ca.MX.sym("sigma"), ca.MX.sym("lam_g", m)
    P, EPS = PF[:np_], PF[np_]
    covered = np.zeros(m, bool)
    covered_pairs = np.zeros(nc_all, bool)
    acc: dict[str, tuple[list, list, list]] = {k: ([], [], []) for k in
                                               ("grad", "jac", "hess", "jG", "jH")}
    for el, er in zip(elements, el_rows, strict=True):
        z, cnt, rows = el.z, el.count, er.expr
        nr = rows.numel()
        lam_l, sig = ca.SX.sym("lam_l", nr), ca.SX.sym("sigma")
        J = ca.jacobian(rows, z)
        Hl = ca.hessian(sig * el.f + (ca.dot(lam_l, rows) if nr else 0), z)[0]
        JG, JH = ca.jacobian(el.G, z), ca.jacobian(el.H, z)
        grad_l = ca.densify(ca.gradient(el.f, z))
        # one Function per evaluator, so that each depends on its own inputs only
        Lm = ca.reshape(LAM[er.rows.reshape(-1).tolist()], nr, cnt) if nr else ca.MX(0, cnt)
        args = [local_matrix(X, el.idx), ca.DM(el.d_values.T), P, EPS]
        grad_fun = ca.Function("element_grad", [z, el.d, p, eps], [grad_l])
        jac_fun = ca.Function("element_jac", [z, el.d, p, eps], [_nz(J)])
        hess_fun = ca.Function("element_hess", [z, el.d, p, eps, sig, lam_l], [_nz(Hl)])
        pairs = ca.Function("element_comp_jac", [z, el.d, p, eps], [_nz(JG), _nz(JH)])
        grad_fun, jac_fun, hess_fun, pairs = (nlp_jit.compiled(f) for f in (
            grad_fun, jac_fun, hess_fun, pairs))
        r3 = pairs.map(cnt, "serial")(*args)
        res = [grad_fun.map(cnt, "serial")(*args), jac_fun.map(cnt, "serial")(*args),
               hess_fun.map(cnt, "serial")(*args, ca.repmat(SIG, 1, cnt), Lm), r3[0], r3[1]]
        covered[er.rows.reshape(-1)] = True
        covered_pairs[el.pairs.reshape(-1)] = True
        _add(acc["grad"], ca.vec(res[0]), el.idx.reshape(-1), np.zeros(el.idx.size, np.int64))
        for key, vals, e, rr_of in (("jac", res[1], J, er.rows), ("jG", res[3], JG, el.pairs),
                                    ("jH", res[4], JH, el.pairs)):
            lr, lc = _triplet_of(e)
            _add(acc[key], ca.vec(vals), rr_of[:, lr].reshape(-1), el.idx[:, lc].reshape(-1))
        lr, lc = _triplet_of(Hl)
        R, C = el.idx[:, lr], el.idx[:, lc]
        keep = (R >= C).reshape(-1)
        _add(acc["hess"], ca.vec(res[2])[np.flatnonzero(keep).tolist()], R.reshape(-1)[keep],
             C.reshape(-1)[keep])

    rf = _rest_functions(x, p, eps, f_rest, gfull, G, H, np.flatnonzero(~covered),
                         np.flatnonzero(~covered_pairs))
    rest_out = [rf[0](X, PF), rf[1](X, PF), rf[2](X, PF, SIG, LAM), *rf[3](X, PF)]
    shapes = {"grad": (n, 1), "jac": (m, n), "hess": (n, n), "jG": (nc_all, n),
              "jH": (nc_all, n)}
    out = {k: _place(acc[k], shapes[k]) + rest_out[i] for i, k in enumerate(shapes)}
    return {
        "grad_f": ca.Function("grad_f", [X, PF], [ca.densify(out["grad"])]),
        "jac_g": ca.Function("jac_g", [X, PF], [out["jac"]]),
        "hess_lag": ca.Function("hess_lag", [X, PF, SIG, LAM], [out["hess"]]),
        "comp_jac": ca.Function("comp_jac", [X, PF], [out["jG"], out["jH"]]),
    }


def _add(acc: tuple[list, list, list], vals: ca.MX, rows: np.ndarray, cols: np.ndarray
         ) -> None:
    acc[0].append(vals)
    acc[1].append(np.asarray(rows, np.int64))
    acc[2].append(np.asarray(cols, np.int64))


def _place(acc: tuple[list, list, list], shape: tuple[int, int]) -> ca.MX:
    """A sparse MX matrix with the accumulated values summed at their (row, col)."""
    if not acc[0]:
        return ca.MX(*shape)
    vals = ca.vertcat(*acc[0])
    rows, cols = np.concatenate(acc[1]), np.concatenate(acc[2])
    if rows.size == 0:
        return ca.MX(*shape)
    key = cols * shape[0] + rows
    uniq, inv = np.unique(key, return_inverse=True)
    r, c = (uniq % shape[0]).astype(np.int64), (uniq // shape[0]).astype(np.int64)
    spars = ca.Sparsity.triplet(shape[0], shape[1], r.tolist(), c.tolist())
    # triplet() orders nonzeros column-major, as np.unique orders the keys: entry j is uniq[j]
    if uniq.size == rows.size:
        nz = vals[np.argsort(inv, kind="stable").tolist()]
    else:
        S = ca.DM(ca.Sparsity.triplet(uniq.size, rows.size, inv.tolist(),
                                      list(range(rows.size))), 1.0)
        nz = ca.mtimes(S, vals)
    return ca.MX(spars, nz)


def _rest_functions(x: ca.SX, p: ca.SX, eps: ca.SX, f_rest: Any, gfull: ca.SX, G: ca.SX,
                    H: ca.SX, rest: np.ndarray, prest: np.ndarray
                    ) -> tuple[ca.Function, ...]:
    """The derivatives of what no element covers, as full-size sparse matrices: (x, pfull) ->
    grad; (x, pfull) -> jac; (x, pfull, sigma, lam) -> hess; (x, pfull) -> (jac G, jac H)."""
    n, m = x.numel(), gfull.numel()
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam_g", m)
    f_rest = ca.SX(f_rest)
    rl = rest.tolist()
    g_rest = gfull[rl] if rl else ca.SX(0, 1)
    grad = ca.gradient(f_rest, x)
    jac = _embed_rows(ca.jacobian(g_rest, x), rest, m)
    lag = sigma * f_rest + (ca.dot(lam[rl], g_rest) if rl else 0)
    hess = ca.tril(ca.hessian(lag, x)[0])
    pl = prest.tolist()
    jG = _embed_rows(ca.jacobian(G[pl], x) if pl else ca.SX(0, n), prest, G.numel())
    jH = _embed_rows(ca.jacobian(H[pl], x) if pl else ca.SX(0, n), prest, H.numel())
    pf = ca.vertcat(p, eps)
    return (ca.Function("rest_grad", [x, pf], [grad]), ca.Function("rest_jac", [x, pf], [jac]),
            ca.Function("rest_hess", [x, pf, sigma, lam], [hess]),
            ca.Function("rest_comp_jac", [x, pf], [jG, jH]))


def _embed_rows(J: ca.SX, rows: np.ndarray, m: int) -> ca.SX:
    """J's rows placed at ``rows`` of an m-row sparse matrix."""
    r, c = _triplet_of(J)
    if r.size == 0:
        return ca.SX(m, J.size2())
    spars = ca.Sparsity.triplet(m, J.size2(), rows[r].tolist(), c.tolist())
    # rows are increasing, so the column-major order of the nonzeros is kept
    return ca.SX(spars, _nz(J))


def _nz(e: ca.SX) -> ca.SX:
    """The structural nonzeros of e as a column, in CasADi's (column-major) order."""
    return e.nz[:] if e.nnz() else ca.SX(0, 1)
