"""The MPCC's own stationarity test (called by kkt.verify on problems with complementarity pairs).

A KKT point of a transcribed NLP need not be a stationary point of the MPCC: the smoothed
Fischer-Burmeister row of mpcc-toy has gradient (1, 1) at the biactive point (0, 0), so (0, 0)
(f = 2, while f* = 1) is a KKT point of that NLP, but no local minimum of the MPCC. The test
asks for *strong stationarity* (Scheel & Scholtes 2000), the first-order condition of the MPCC
that holds at its local minima under MPCC-LICQ:

    grad f + J0' lam + lam_x + JG' nu + JH' xi = 0,
    nu_k = 0 where G_k > 0,  xi_k = 0 where H_k > 0,  nu_k, xi_k <= 0 where G_k = H_k = 0

(robobench's sign convention: a multiplier of a lower bound that is active is <= 0).

The MPCC multipliers come from the NLP multipliers kkt.verify accepted, by the chain rule: a
transcription row c(G_k, H_k) (G*H, G*H - eps, (G + eps)(H + eps) - eps^2, the smoothed
Fischer-Burmeister function) with multiplier lam contributes lam * dc/dG to nu_k and lam * dc/dH
to xi_k; a side's own row or bound (G_k >= 0) contributes its multiplier (a bound of a plain
variable side only where it is that 0 bound: a bound x_j >= 10 is the problem's own). The
stationarity residual is then the NLP's, unchanged (the chain rule is exact), so what remains
to check is the sign and complementarity of (nu, xi), with t = max(tol.mpcc, tol.active):

    sign         max over pairs with G_k, H_k <= t of max(0, nu_k, xi_k)   (a dual infeasibility:
                 judged like stationarity, scaled by the capped s_c and absolutely)
    complementarity  max over sides > t of |nu_k| G_k, |xi_k| H_k          (like complementarity)

Under MPCC-LICQ (nu, xi) are unique, so a failure means the point is not strongly stationary; at
a degenerate point another NLP multiplier could map to valid ones, and the test may reject a
point that is strongly stationary: it never accepts one that is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
