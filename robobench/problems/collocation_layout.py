"""Where the collocation's variables sit in x, and what they mean: plain data and numpy.

:class:`Layout` is the JSON-able record a report rebuilds q(t), q̇(t), u(t) and the point
variables from, without CasADi; :func:`allocate` lays the variables out interval by interval
(the order of the Jacobian's band and of ``nlp.stages``); :func:`initial_guess` fills x0.
The scheme itself is described in :mod:`robobench.problems.collocation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robobench.nlp import as_vector

POLYS = ("standard", "lagrange", "chebyshev", "scaled")
"""State parametrisations: standard shifted monomials, Lagrange at equidistant nodes, Lagrange at
Chebyshev-Lobatto nodes, and the shifted monomials with c, d scaled by h, h**2."""
#: the bases whose parameters are the monomial coefficients (a = q(t_k), b = q'(t_k), c, d;
#: "scaled" holds c h and d h**2): their variable blocks are named a, b, c, d
MONOMIAL = ("standard", "scaled")

#: collocation points as fractions of the interval: the two Gauss-Legendre points
COLLOCATION_S = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)

NODES = {
    "lagrange": (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0),
    "chebyshev": (0.0, 0.25, 0.75, 1.0),  # (1 - cos(k π / 3)) / 2
}


@dataclass
class Layout:
    """Indices of the decision variables and the point set of one transcription.

    ``state_idx[k][i][j]``: x index of parameter i (coefficient i in the standard basis, node
    value i in a Lagrange basis) of coordinate j on interval k; ``coef = basis @ params``
    gives the standard coefficients (a, b, c, d). ``u_idx[k][s]``: the control of half s of
    interval k. ``w_idx[p]``: the point variables of point p, whose interval, offset τ, time,
    kind ("grid" / "collocation") and control half are ``point_*[p]``.
    """

    N: int
    T: float
    poly: str
    nq: int
    nu: int
    nw: int
    basis: list[list[float]]
    state_idx: list[list[list[int]]]
    u_idx: list[list[list[int]]]
    w_idx: list[list[int]]
    point_k: list[int]
    point_tau: list[float]
    point_t: list[float]
    point_kind: list[str]
    point_half: list[int]
    at_grid: bool
    q_names: list[str] = field(default_factory=list)
    u_names: list[str] = field(default_factory=list)
    w_names: list[str] = field(default_factory=list)

    @property
    def h(self) -> float:
        return self.T / self.N

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Layout:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    def point_index(self, t: float) -> int:
        """The point whose time is ``t`` (within 1e-9 T); ValueError if there is none."""
        tt = np.asarray(self.point_t)
        p = int(np.argmin(np.abs(tt - t)))
        if abs(tt[p] - t) > 1e-9 * max(1.0, self.T):
            kinds = "collocation and grid" if self.at_grid else "collocation"
            raise ValueError(f"no point at t={t:g} (the {kinds} points are "
                             f"{', '.join(f'{v:.4g}' for v in tt[:6])}, ...); "
                             "use at_grid=True for events at grid points")
        return p

    # ---------------------------------------------------------------- numpy evaluation
    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """Standard coefficients, shape (N, 4, nq): [k, i, j] = coefficient i of q_j on k."""
        x = np.asarray(x, float).reshape(-1)
        z = x[np.asarray(self.state_idx, dtype=np.int64)]  # (N, 4, nq)
        return np.einsum("il,klj->kij", np.asarray(self.basis), z)

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, float).reshape(-1), 0.0, self.T)
        # the 1e-9 keeps t = k h (computed with rounding) on interval k, where u starts
        k = np.minimum(np.floor(t / self.h + 1e-9).astype(np.int64), self.N - 1)
        return k, t - k * self.h

    def state(self, x: np.ndarray, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at times t, each of shape (len(t), nq)."""
        C = self.coefficients(x)
        k, tau = self._locate(t)
        ck = C[k]  # (M, 4, nq)
        one, z = np.ones_like(tau), np.zeros_like(tau)
        e0 = np.stack([one, tau, tau**2, tau**3], axis=1)
        e1 = np.stack([z, one, 2 * tau, 3 * tau**2], axis=1)
        e2 = np.stack([z, z, 2 * one, 6 * tau], axis=1)
        return tuple(np.einsum("mi,mij->mj", e, ck) for e in (e0, e1, e2))  # type: ignore

    def control(self, x: np.ndarray, t: Any) -> np.ndarray:
        """u at times t (right-continuous; the last half at t = T), shape (len(t), nu)."""
        x = np.asarray(x, float).reshape(-1)
        k, tau = self._locate(t)
        half = (tau >= 0.5 * self.h - 1e-12 * self.h).astype(np.int64)
        U = x[np.asarray(self.u_idx, dtype=np.int64)]  # (N, 2, nu)
        return U[k, half]

    def points(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """t, kind, q, qd, u and w at every point (w has shape (P, nw))."""
        x = np.asarray(x, float).reshape(-1)
        t = np.asarray(self.point_t)
        q, qd, _ = self.state(x, t)
        U = x[np.asarray(self.u_idx, dtype=np.int64)]
        u = U[np.asarray(self.point_k), np.asarray(self.point_half)]
        w = x[np.asarray(self.w_idx, dtype=np.int64)] if self.nw else np.zeros((t.size, 0))
        return {"t": t, "kind": np.asarray(self.point_kind), "q": q, "qd": qd, "u": u,
                "w": w.reshape(t.size, self.nw)}


def basis_matrix(poly: str, h: float) -> np.ndarray:
    """B with (a, b, c, d) = B @ params: identity for the standard basis, the inverse
    Vandermonde of the nodes for a Lagrange basis."""
    if poly == "standard":
        return np.eye(4)
    if poly == "scaled":
        return np.diag([1.0, 1.0, 1.0 / h, 1.0 / h**2])
    if poly not in NODES:
        raise ValueError(f"unknown polynomial basis {poly!r}; known: {', '.join(POLYS)}")
    tau = np.asarray(NODES[poly]) * h
    V = np.vander(tau, 4, increasing=True)
    return np.linalg.inv(V)

def as_column(e: Any) -> ca.SX:
    """Any CasADi-convertible value as an SX column."""
    e = ca.SX(e)
    return ca.reshape(e, e.numel(), 1)


def add_point_terms(rows: Any, ocp: Any, kind: str, qp: ca.SX, vp: ca.SX, up: ca.SX,
                    wp: ca.SX, tp: Any) -> Any:
    """The path constraints and complementarity pairs of one collocation point (of ``kind``),
    added to ``rows`` (``add(expr, lb, ub, name)``, ``pair(G, H, name)``); returns the point
    cost (0 without one). One implementation for both constructions, which must build the
    same rows."""
    for pc in ocp.path_constraints:
        if pc.where == "points" or pc.where == kind:
            out = as_column(pc.fn(qp, vp, up, wp, tp))
            rows.add(out, as_vector(pc.lb, out.numel(), pc.name),
                     as_vector(pc.ub, out.numel(), pc.name), pc.name)
    for cp in ocp.complementarity:
        rows.pair(cp.G(qp, vp, up, wp, tp), cp.H(qp, vp, up, wp, tp), cp.name)
    return 0.0 if ocp.point_cost is None else ocp.point_cost(qp, vp, up, wp, tp)


def e_row(tau: float, der: int) -> np.ndarray:
    """The functional on the standard coefficients (a, b, c, d) giving q^(der)(t_k + tau)."""
    if der == 0:
        return np.array([1.0, tau, tau**2, tau**3])
    if der == 1:
        return np.array([0.0, 1.0, 2 * tau, 3 * tau**2])
    return np.array([0.0, 0.0, 2.0, 6 * tau])


def unit_param(poly_basis: np.ndarray, tau: float, der: int) -> int | None:
    """The parameter index i when q^(der)(t_k + tau) is the single parameter i of its
    coordinate (then a bound on that value is a bound on a variable), else None."""
    ell = e_row(tau, der) @ poly_basis
    nz = np.flatnonzero(np.abs(ell) > 1e-12 * np.max(np.abs(ell)))
    if nz.size == 1 and abs(ell[nz[0]] - 1.0) < 1e-12:
        return int(nz[0])
    return None


@dataclass
class Allocation:
    """Variable indices of one transcription, interval by interval: params (4 x nq), u
    (2 x nu), then w at the interval's points; the final grid point's w last."""

    n: int
    state_idx: np.ndarray  # (N, 4, nq)
    u_idx: np.ndarray  # (N, 2, nu)
    pts: list[tuple[int, float, str, int]]  # (k, tau, kind, half)
    w_idx: list[np.ndarray]

    def pts_of(self) -> dict[int, list[int]]:
        out: dict[int, list[int]] = {}
        for p, (k, _, _, _) in enumerate(self.pts):
            out.setdefault(k, []).append(p)
        return out


def local_points(k: int, N: int, h: float, at_grid: bool) -> list[tuple[int, float, str, int]]:
    """The points of interval k in their order: its start grid point (with at_grid), the two
    collocation points, and on the last interval the final grid point (with at_grid)."""
    pts = ([(k, 0.0, "grid", 0)] if at_grid else []) + [
        (k, COLLOCATION_S[0] * h, "collocation", 0),
        (k, COLLOCATION_S[1] * h, "collocation", 1)]
    if at_grid and k == N - 1:
        pts.append((N - 1, h, "grid", 1))
    return pts


def allocate(N: int, nq: int, nu: int, nw: int, h: float, at_grid: bool) -> Allocation:
    """Lay out the variables (see :class:`Allocation`)."""
    state_idx = np.zeros((N, 4, nq), dtype=np.int64)
    u_idx = np.zeros((N, 2, nu), dtype=np.int64)
    pts: list[tuple[int, float, str, int]] = []
    w_idx: list[np.ndarray] = []
    n = 0
    for k in range(N):
        state_idx[k] = np.arange(n, n + 4 * nq).reshape(4, nq)
        n += 4 * nq
        u_idx[k] = np.arange(n, n + 2 * nu).reshape(2, nu)
        n += 2 * nu
        for pt in local_points(k, N, h, at_grid):
            if pt[0] == N - 1 and pt[1] == h and pt[2] == "grid":
                continue  # the final grid point's w comes last
            pts.append(pt)
            w_idx.append(np.arange(n, n + nw))
            n += nw
    if at_grid:
        pts.append((N - 1, h, "grid", 1))
        w_idx.append(np.arange(n, n + nw))
        n += nw
    return Allocation(n, state_idx, u_idx, pts, w_idx)


def make_layout(al: Allocation, N: int, T: float, poly: str, nq: int, nu: int, nw: int,
                B: np.ndarray, at_grid: bool, names: tuple[Any, Any, Any]) -> Layout:
    h = T / N
    pts = al.pts
    return Layout(N=N, T=T, poly=poly, nq=nq, nu=nu, nw=nw, basis=B.tolist(),
                  state_idx=al.state_idx.tolist(), u_idx=al.u_idx.tolist(),
                  w_idx=[w.tolist() for w in al.w_idx], point_k=[p[0] for p in pts],
                  point_tau=[p[1] for p in pts], point_t=[k * h + tau for k, tau, _, _ in pts],
                  point_kind=[p[2] for p in pts], point_half=[p[3] for p in pts],
                  at_grid=at_grid, q_names=list(names[0]), u_names=list(names[1]),
                  w_names=list(names[2]))


def initial_guess(al: Allocation, N: int, h: float, nq: int, nu: int, nw: int, B: np.ndarray,
                  q_guess: Any, u_guess: Any, w_guess: Any) -> np.ndarray:
    """x0: the posture held at rest (or a guessed path interpolated at 4 nodes, exact for
    cubics), a constant control, default point values (not yet clipped to the bounds)."""
    x0 = np.zeros(al.n)
    ug, wg = as_vector(u_guess, nu, "u_guess"), as_vector(w_guess, nw, "w_guess")
    Vh = np.vander(np.asarray(NODES["lagrange"]) * h, 4, increasing=True)
    for k in range(N):
        if callable(q_guess):
            vals = np.array([as_vector(q_guess(k * h + s * h), nq, "q_guess")
                             for s in NODES["lagrange"]])
            coef = np.linalg.solve(Vh, vals)
        else:
            coef = np.zeros((4, nq))
            coef[0] = as_vector(q_guess, nq, "q_guess")
        x0[al.state_idx[k]] = np.linalg.solve(B, coef)  # params with B @ params = coef
        x0[al.u_idx[k]] = ug
    for w in al.w_idx:
        x0[w] = wg
    return x0


def var_blocks(al: Allocation, poly: str, nw: int) -> dict[str, np.ndarray]:
    """Names of the variable blocks (for figures)."""
    blocks: dict[str, np.ndarray] = {"u": al.u_idx.reshape(-1)}
    if poly in MONOMIAL:
        for i, c in enumerate("abcd"):
            blocks[c] = al.state_idx[:, i, :].reshape(-1)
    else:
        blocks["nodes"] = al.state_idx.reshape(-1)
    if nw:
        blocks["w"] = np.concatenate(al.w_idx)
    return blocks
