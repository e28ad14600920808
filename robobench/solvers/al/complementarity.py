"""The end game of ``al`` on complementarity pairs transcribed as products.

With ``product-eq`` (``G_k H_k = 0``) or ``product-ineq`` (``G_k H_k <= 0``), and ``G, H >= 0``,
the augmented Lagrangian drives the products to zero but not the pairs: on a biactive pair
(``G_k = H_k = 0`` at the solution) the product's Jacobian row ``H_k grad G_k + G_k grad H_k``
vanishes, the multiplier of the row grows without bound, the penalty climbs to ``mu_max``,
and the run stops with ``G_k ~ H_k ~ sqrt(||c - s||)``, e.g. ``2e-4`` for a product of 5e-8
(mpcc-ralph1, mpcc-scholtes4 before this module: "acceptable", not solved).

The end game identifies the branch and solves the *tightened* problem (TNLP) of MPCC theory
(Scheel & Scholtes 2000): for each pair the side that is smaller is fixed at 0, both sides
when the pair is biactive (``max(G_k, H_k) <= tau``), and the product row is dropped. The
TNLP is the same NLP with other bounds (a fixed variable side gets ``ubx = 0``, a row side
``ubg = 0``, the product row ``(-inf, inf)``), so the polish is another run of the same
outer loop from the current point and multipliers, and costs no new kind of evaluation.
It satisfies LICQ where the MPCC satisfies MPCC-LICQ, and the AL converges on it fast.

A TNLP solution is a point of the original NLP with ``G_k H_k = 0`` exactly. Its multipliers
map back (:func:`original_multipliers`): a fixed side's multiplier ``m <= 0`` is a valid
multiplier of ``G_k >= 0`` at its lower bound and stays there; otherwise (``m > 0``, which
``G_k >= 0`` cannot carry) it moves to the product row as ``nu_k = m / H_k``, since the row's
gradient at ``G_k = 0`` is ``H_k grad G_k``; that needs ``H_k > 0``, which a pair with only
``G_k`` fixed has. A biactive pair keeps both multipliers where they are: they are the
multipliers of strong stationarity, and a positive one is a certificate that the point is not
strongly stationary (the verifier then rejects it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robobench.nlp import INF, NLP
from robobench.solvers.al.model import ALModel

#: transcriptions whose rows are the products G_k H_k (and which the end game handles)
PRODUCT_FORMS = ("product-eq", "product-ineq")
#: a pair is biactive when both sides are below max(TAU_MIN, TAU_FACTOR sqrt(|G_k H_k|))
TAU_MIN, TAU_FACTOR = 1e-6, 10.0
#: the tightened problem is solved only if the AL's point nearly satisfies it already (fixing
#: a variable side at 0 moves the rows it enters by J dx: quadruped-ig-mpcc, min(G, H) 9e-6,
#: starts the tightened problem at 2.6e-4; a wrong identification at 3.4, arm-two-walls N=50)
START_RESIDUAL = 1e-2


def applies(nlp: NLP) -> bool:
    return bool(nlp.meta.n_comp) and nlp.formulation.split(":")[0] in PRODUCT_FORMS and \
        len(getattr(nlp, "comp_form_rows", ())) == nlp.meta.n_comp


@dataclass
class Branch:
    """Which side of each pair is fixed at 0 (both for a biactive pair)."""

    G: np.ndarray
    H: np.ndarray
    fix_G: np.ndarray
    fix_H: np.ndarray


def side_values(nlp: NLP, model: ALModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G, H) at x from x itself or the model's cached (unscaled) rows: no new evaluation."""
    c = model.constraint_values(x) / model.dg

    def values(where: list[tuple[str, int]]) -> np.ndarray:
        return np.array([x[i] if kind == "x" else c[i] for kind, i in where])

    return values(nlp.comp_sides[0]), values(nlp.comp_sides[1])


def identify(G: np.ndarray, H: np.ndarray) -> Branch:
    """Fix the smaller side of each pair; both when the pair is biactive: both sides within
    ``TAU_FACTOR`` of the pair's own ``sqrt(|G_k H_k|)`` (the AL path approaches a biactive
    limit with ``G_k ~ H_k``), or below ``TAU_MIN``. A pair with a small gap and a tiny
    force, ``G_k = 2e-3, H_k = 1e-9``, is not biactive: fixing its gap would move the point
    far (arm-two-walls N = 50 before this test: the tightened problem started at
    ``||c - s|| = 3.4``)."""
    tau = np.maximum(TAU_MIN, TAU_FACTOR * np.sqrt(np.abs(G * H)))
    fix_G = G <= H
    fix_H = ~fix_G
    bi = np.maximum(G, H) <= tau
    return Branch(G, H, fix_G | bi, fix_H | bi)


def comp_residual(G: np.ndarray, H: np.ndarray) -> float:
    return float(np.max(np.abs(np.minimum(G, H)), initial=0.0))


class Tightened:
    """Context manager: the model's bounds become the TNLP's, and are restored after."""

    def __init__(self, nlp: NLP, model: ALModel, branch: Branch):
        self.nlp, self.model, self.branch = nlp, model, branch

    def __enter__(self) -> Tightened:
        m = self.model
        self.saved = (m.lbx.copy(), m.ubx.copy(), m.lbg.copy(), m.ubg.copy())
        rows = np.asarray(self.nlp.comp_form_rows)
        m.lbg[rows], m.ubg[rows] = -INF, INF
        for fix, where in ((self.branch.fix_G, self.nlp.comp_sides[0]),
                           (self.branch.fix_H, self.nlp.comp_sides[1])):
            for k in np.flatnonzero(fix):
                kind, i = where[k]
                if kind == "x":
                    m.ubx[i] = m.lbx[i]
                else:
                    m.ubg[i] = m.lbg[i]
        m.set_multipliers(m.lam, m.mu)  # the magic step depends on the bounds
        return self

    def __exit__(self, *exc: object) -> None:
        m = self.model
        for cur, old in zip((m.lbx, m.ubx, m.lbg, m.ubg), self.saved, strict=True):
            cur[:] = old
        m.set_multipliers(m.lam, m.mu)


def strongly_stationary(nlp: NLP, branch: Branch, lam_g: np.ndarray, lam_x: np.ndarray,
                        tol: float) -> bool:
    """True when no biactive pair has a side multiplier of the wrong sign (``> tol``: the
    side's lower bound ``>= 0`` pushes it up). Otherwise the point is at best B-stationary
    and the product transcription has no KKT multipliers at it (mpcc-ralph1 at the origin),
    so the end game's point is not returned."""
    for k in np.flatnonzero(branch.fix_G & branch.fix_H):
        for where in (nlp.comp_sides[0][k], nlp.comp_sides[1][k]):
            kind, i = where
            if (lam_x if kind == "x" else lam_g)[i] > tol:
                return False
    return True


#: how close to the limit the path point of a non-strongly-stationary limit is taken
PATH_T = 1e-7


def path_point(nlp: NLP, branch: Branch, x_lim: np.ndarray, x_al: np.ndarray,
               lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """A point of the AL path close to a limit that is only B-stationary.

    At such a limit ``x*`` (mpcc-ralph1, mpcc-scholtes4 at the origin) the product
    transcription has no KKT multipliers, but its approximate KKT points approach it: the
    AL's own iterates ``x(t)`` with ``G, H ~ t`` and product multiplier ``nu ~ 1/t`` (the
    row's gradient is ``O(t)``), which stop at ``t0 ~ sqrt(eta*)`` when mu reaches mu_max.
    Moving along the segment ``x* + s (x_al - x*)``, ``s = PATH_T / t0``, continues that path
    to ``t = PATH_T``: for linear G, H and constraints exactly (stationarity, with
    ``nu / s``, is unchanged), otherwise to first order. The caller checks the result."""
    bi = branch.fix_G & branch.fix_H
    if not bi.any():
        return None
    t0 = float(np.max(np.maximum(branch.G[bi], branch.H[bi])))
    if not t0 > PATH_T:
        return None
    s = PATH_T / t0
    lam = lam_g.copy()
    rows = np.asarray(nlp.comp_form_rows)
    lam[rows] = lam[rows] / s
    return x_lim + s * (x_al - x_lim), lam, s


def original_multipliers(nlp: NLP, branch: Branch, lam_g: np.ndarray, lam_x: np.ndarray,
                         G: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The TNLP's multipliers as multipliers of the product transcription (module
    docstring), at the TNLP's point, whose sides are ``(G, H)``.

    The product row's gradient there is ``H_k grad G_k`` (G_k fixed at 0), so a moved
    multiplier is divided by the free side's value *at that point*, not at the AL's point
    where the branch was identified: with the latter, a free side that moved by a few percent
    during the tightened solve left stationarity residuals of 0.1 on the fixed sides
    (quadruped-walk:N=10,periodic=1, docs/locomotion.md)."""
    lam_g, lam_x = lam_g.copy(), lam_x.copy()
    rows = nlp.comp_form_rows
    for k in range(len(rows)):
        lam_g[rows[k]] = 0.0
        biactive = branch.fix_G[k] and branch.fix_H[k]
        for fixed, where, other in ((branch.fix_G[k], nlp.comp_sides[0][k], H[k]),
                                    (branch.fix_H[k], nlp.comp_sides[1][k], G[k])):
            if not fixed or biactive:
                continue
            kind, i = where
            vec = lam_x if kind == "x" else lam_g
            if vec[i] > 0.0 and other > 0.0:
                lam_g[rows[k]] += vec[i] / other
                vec[i] = 0.0
    return lam_g, lam_x


def tightened_multipliers(nlp: NLP, branch: Branch, lam_g: np.ndarray, G: np.ndarray,
                          H: np.ndarray) -> np.ndarray:
    """The product transcription's row multipliers (the AL's, at the point whose sides are
    ``(G, H)``) as a start for the TNLP: the inverse of :func:`original_multipliers`.

    In the TNLP a product row is free, so its multiplier is 0, and a fixed row side
    ``G_k = 0`` carries what the product row's gradient ``H_k grad G_k`` carried:
    ``nu_k H_k``. Passed on unmapped, the product rows' multipliers made the TNLP's first
    subproblems (penalty 10) leave the AL's point (quadruped-walk N = 20: ``||c - s||``
    1.98 at the first outer iteration, docs/locomotion.md). A variable side has no row
    multiplier in the AL (the box is projected), and a biactive pair's product multiplier
    cannot be split: both just lose it."""
    lam_g = lam_g.copy()
    rows = nlp.comp_form_rows
    for k in range(len(rows)):
        nu = lam_g[rows[k]]
        lam_g[rows[k]] = 0.0
        if branch.fix_G[k] and branch.fix_H[k]:
            continue
        for fixed, where, other in ((branch.fix_G[k], nlp.comp_sides[0][k], H[k]),
                                    (branch.fix_H[k], nlp.comp_sides[1][k], G[k])):
            kind, i = where
            if fixed and kind == "g":
                lam_g[i] += nu * other
    return lam_g
