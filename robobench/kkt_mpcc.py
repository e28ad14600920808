"""The MPCC's own stationarity test (called by kkt.verify on problems with complementarity pairs).

A KKT point of a transcribed NLP need not be a stationary point of the MPCC: the smoothed
Fischer-Burmeister row of mpcc-toy has gradient (1, 1) at the biactive point (0, 0), so (0, 0)
(f = 2, while f* = 1) is a KKT point of that NLP, but no local minimum of the MPCC. With the
MPCC's own multipliers nu, xi on the sides G, H (robobench's sign convention: the multiplier of
an active lower bound is <= 0),

    grad f + J0' lam + lam_x + JG' nu + JH' xi = 0,   nu_k = 0 where G_k > 0, xi_k = 0 where H_k > 0

and at a biactive pair (G_k = H_k = 0)

    strong (S):  nu_k <= 0 and xi_k <= 0
    M:           S, or nu_k xi_k = 0 (either side's multiplier free, the other zero)

S-stationarity is what holds at a local minimum under MPCC-LICQ; M-stationarity holds at every
local minimum under the much weaker MPCC-GCQ (Flegel & Kanzow 2005) -- ralph1 and scholtes4 have
solutions that are M- but not S-stationary -- and a C-stationary point that is not M-stationary
(the Fischer-Burmeister (0, 0) above: nu = xi = 2 > 0) is no local minimum. ``verified`` asks
for M-stationarity:

1. the accepted NLP multipliers, mapped to (nu, xi) by the chain rule (a transcription row
   c(G_k, H_k) with multiplier lam contributes lam dc/dG and lam dc/dH; a side's own row or bound
   its multiplier), so that the stationarity residual is the NLP's: if they are S-stationary, so
   is the point (``strong``);
2. otherwise, with at most M_SEARCH_MAX_BIACTIVE biactive pairs, a search over the three cases
   of each (nu_k = 0, xi_k = 0, both <= 0): one sign-constrained least-squares fit each (dense
   BVLS; kkt.py's machinery), the point is M-stationary if one fits (``M``), else ``not``;
3. with more biactive pairs the question is left ``undecided`` (stated, not failed).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from robobench.nlp import NLP, parse_formulation


@dataclass
class MpccStationarity:
    sign: float            # largest wrong-signed biactive multiplier
    sign_scaled: float
    comp: float            # largest |multiplier| * side value on the sides that are not zero
    comp_scaled: float

    @property
    def worst(self) -> float:
        return max(self.sign, self.comp)


def _row_partials(form: str, eps: float, G: np.ndarray, H: np.ndarray
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(dc/dG, dc/dH) per pair for each block of n_comp transcription rows, in row order."""
    if form in ("product-eq", "product-ineq", "scholtes"):
        return [(H, G)]
    if form == "lin-fukushima":
        return [(H, G), (H + eps, G + eps)]
    if form == "fischer-burmeister":
        r = np.sqrt(G**2 + H**2 + 2 * eps**2 + 1e-16)  # as nlp.py transcribes it
        return [(1 - G / r, 1 - H / r)]
    raise ValueError(f"no chain rule for formulation {form!r}")


def mpcc_multipliers(nlp: NLP, x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(G, H, nu, xi): the pair values and the MPCC multipliers of the NLP multipliers."""
    n_comp = nlp.meta.n_comp
    G, H = nlp.comp_values(x)
    mult = np.zeros((2, n_comp))
    for side, k, j in nlp.comp_plain:
        if nlp.lbx[j] == 0.0 and lam_x[j] < 0.0:  # the side's own bound x_j >= 0 acting
            mult[side, k] += lam_x[j]
    for i, (side, k) in enumerate(nlp.comp_side_rows):
        mult[side, k] += lam_g[nlp.comp_row_start + i]
    form, _ = parse_formulation(nlp.formulation)
    row = nlp.comp_product_start
    for dG, dH in _row_partials(form, nlp.eps_comp, G, H):
        lam = lam_g[row:row + n_comp]
        mult[0] += lam * dG
        mult[1] += lam * dH
        row += n_comp
    return G, H, mult[0], mult[1]


def strong_stationarity(nlp: NLP, x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray,
                        active: float, scale_max: float) -> MpccStationarity:
    """The sign and complementarity of the MPCC multipliers (module docstring)."""
    G, H, nu, xi = mpcc_multipliers(nlp, x, lam_g, lam_x)
    bi = (G <= active) & (H <= active)
    sign = float(np.max(np.maximum(0.0, np.concatenate([nu[bi], xi[bi]])), initial=0.0))
    comp = float(np.max(np.concatenate([np.abs(nu) * np.where(G > active, G, 0.0),
                                        np.abs(xi) * np.where(H > active, H, 0.0)]),
                        initial=0.0))
    s_c = min(scale_max, max(1.0, float(np.max(np.abs(np.concatenate([nu, xi])), initial=0.0))))
    return MpccStationarity(sign, sign / s_c, comp, comp / s_c)


#: the M-stationarity search (3**b fits) is done up to this many biactive pairs
M_SEARCH_MAX_BIACTIVE = 6


def m_stationary(nlp: NLP, x: np.ndarray, gx: np.ndarray, grad: np.ndarray, J: Any,
                 tol: Any) -> tuple[bool, float]:
    """(M-stationary?, best residual) by the search over the biactive cases (docstring, 2.)."""
    from robobench.kkt import _comp, _exact_sign_lsq, active_sets

    n = nlp.n
    m0 = nlp.comp_row_start
    lbg, ubg = nlp.lbg[:m0], nlp.ubg[:m0]
    glo, ghi = active_sets(gx[:m0], lbg, ubg, tol.active)
    eq = lbg == ubg
    grow = np.flatnonzero(eq | glo | ghi)
    xlo, xhi = active_sets(x, nlp.lbx, nlp.ubx, tol.active)
    side_bound = np.zeros(n, bool)
    for _side, _k, j in nlp.comp_plain:
        side_bound[j] = nlp.lbx[j] == 0.0
    xlo &= ~side_bound  # a side's own bound is that side's column below
    xrow = np.flatnonzero(xlo | xhi)
    G, H = nlp.comp_values(x)
    JG, JH = nlp.comp_jacobians(x)
    t = max(tol.mpcc, tol.active)
    aG, aH = G <= t, H <= t
    bi = np.flatnonzero(aG & aH)
    kG, kH = np.flatnonzero(aG), np.flatnonzero(aH)
    E = sp.csr_matrix((np.ones(xrow.size), (xrow, np.arange(xrow.size))), shape=(n, xrow.size))
    A = sp.hstack([J[:m0][grow].T, E, JG[kG].T, JH[kH].T]).tocsc()
    base = np.concatenate([np.where(eq[grow], 0.0, np.where(glo[grow], -1.0, 1.0)),
                           np.where(xlo[xrow], -1.0, 1.0), np.zeros(kG.size), np.zeros(kH.size)])
    col_G = grow.size + xrow.size + np.searchsorted(kG, bi)
    col_H = grow.size + xrow.size + kG.size + np.searchsorted(kH, bi)
    best = np.inf
    for case in itertools.product(range(3), repeat=bi.size):
        sign = base.copy()
        keep = np.ones(A.shape[1], bool)
        for c, cg, ch in zip(case, col_G, col_H, strict=True):
            if c == 0:      # nu_k = 0, xi_k free
                keep[cg] = False
            elif c == 1:    # xi_k = 0, nu_k free
                keep[ch] = False
            else:           # both of the lower-bound sign
                sign[cg] = sign[ch] = -1.0
        cols = np.flatnonzero(keep)
        y = np.zeros(A.shape[1])
        if cols.size:
            y[cols] = _exact_sign_lsq(A[:, cols], grad, sign[cols])
            y[cols] = np.where(sign[cols] * y[cols] < 0, 0.0, y[cols])
        r = float(np.max(np.abs(A @ y + grad), initial=0.0))
        lam_g = np.zeros(m0)
        lam_g[grow] = y[:grow.size]
        comp = float(np.max(_comp(lam_g, gx[:m0], lbg, ubg), initial=0.0))
        s_d = min(tol.scale_max, max(1.0, float(np.max(np.abs(grad), initial=0.0))))
        if r / s_d <= tol.dual and r <= tol.dual_abs and comp <= tol.complementarity_abs:
            return True, r
        best = min(best, r)
    return False, best
