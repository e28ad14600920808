"""The collocation transcribed point by point: every expression built on the global symbols.

The construction robobench used before the mapped one (:mod:`.collocation_blocks`), kept as its
reference (tests compare the two on every feature) and as the fallback for models whose
callables cannot take a symbolic time (e.g. branching on ``t`` in Python): those are evaluated
at numeric times here. Its build time grows with N times the whole graph's differentiation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef, as_vector
from robobench.problems.collocation_layout import (
    COLLOCATION_S,
    NODES,
    Layout,
    add_point_terms,
    allocate,
    as_column,
    basis_matrix,
    e_row,
    var_blocks,
)
from robobench.problems.collocation_stages import stage_spec, w_by_interval

if TYPE_CHECKING:
    from robobench.problems.collocation import OCP


class _Rows:
    """Accumulates constraint rows with their bounds, and complementarity pairs."""

    def __init__(self) -> None:
        self.g: list[ca.SX] = []
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.G: list[ca.SX] = []
        self.H: list[ca.SX] = []

    def add(self, expr: Any, lb: Any, ub: Any, name: str = "") -> None:
        e = as_column(expr)
        n = e.numel()
        if n == 0:
            return
        lo = as_vector(lb, n, f"lb of {name or 'row'}")
        hi = as_vector(ub, n, f"ub of {name or 'row'}")
        keep = np.isfinite(lo) | np.isfinite(hi)
        if not keep.all():
            idx = np.flatnonzero(keep)
            if idx.size == 0:
                return
            e = ca.vertcat(*[e[int(i)] for i in idx])
            lo, hi = lo[idx], hi[idx]
        self.g.append(e)
        self.lb.append(lo)
        self.ub.append(hi)

    def count(self) -> int:
        return int(sum(e.numel() for e in self.g))

    def pair(self, G: Any, H: Any, name: str = "") -> None:
        G, H = as_column(G), as_column(H)
        if G.numel() != H.numel():
            raise ValueError(f"complementarity {name!r}: G and H lengths differ")
        self.G.append(G)
        self.H.append(H)


def transcribe_pointwise(ocp: OCP, N: int, poly: str = "standard", *, at_grid: bool = False,
               quad_points: int = 4, fix_initial: str = "bounds", name: str = "ocp",
               family: str = "traj") -> ProblemDef:
    """The study's collocation NLP of ``ocp`` on N uniform intervals (see module docstring).

    Returns a ProblemDef whose ``info["collocation"]`` is the :class:`Layout` as a dict and
    whose ``var_blocks`` name the coefficient, control and point-variable blocks. Its
    arguments are checked by its one caller, collocation.transcribe.
    """
    nq, nu, nw, T = ocp.nq, ocp.nu, ocp.nw, float(ocp.T)
    h = T / N
    B = basis_matrix(poly, h)
    Bdm = ca.DM(B)

    # ---- variables, interval by interval: params (4 x nq), u (2 x nu), w at its points
    # (the layout both constructions share: collocation_layout.allocate)
    al = allocate(N, nq, nu, nw, h, at_grid)
    n, state_idx, u_idx, pts, w_idx = al.n, al.state_idx, al.u_idx, al.pts, al.w_idx
    x = ca.SX.sym("x", n)
    lbx, ubx = np.full(n, -INF), np.full(n, INF)
    x0 = np.zeros(n)

    def tighten(j: int, lo: float, hi: float) -> None:
        lbx[j] = max(lbx[j], lo)
        ubx[j] = min(ubx[j], hi)

    Z = [ca.reshape(x[state_idx[k].reshape(-1).tolist()], nq, 4).T for k in range(N)]
    # (4 x nq) params -> standard coefficients; the standard basis skips the product
    C = Z if poly == "standard" else [ca.mtimes(Bdm, Zk) for Zk in Z]
    U = [[x[u_idx[k, s].tolist()] for s in range(2)] for k in range(N)]
    W = [x[w.tolist()] if nw else ca.SX(0, 1) for w in w_idx]

    def ev(k: int, tau: float, der: int) -> ca.SX:
        return ca.mtimes(C[k].T, ca.DM(e_row(tau, der)))

    def value_or_row(rows: _Rows, k: int, tau: float, der: int, lo: np.ndarray,
                     hi: np.ndarray, allow_bound: bool, name: str) -> None:
        """lo <= q^(der)(t_k + tau) <= hi per coordinate, as bounds where that value is a
        single variable of the basis, else as rows."""
        ell = e_row(tau, der) @ B  # functional on the params of one coordinate
        nz = np.flatnonzero(np.abs(ell) > 1e-12 * np.max(np.abs(ell)))
        unit = allow_bound and nz.size == 1 and abs(ell[nz[0]] - 1.0) < 1e-12
        expr = ev(k, tau, der)
        for j in range(nq):
            if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
                continue
            if unit:
                tighten(int(state_idx[k, nz[0], j]), lo[j], hi[j])
            else:
                rows.add(expr[j], lo[j], hi[j], name)

    rows = _Rows()
    q_lb, q_ub = as_vector(ocp.q_lb, nq, "q_lb"), as_vector(ocp.q_ub, nq, "q_ub")
    v_lb, v_ub = as_vector(ocp.v_lb, nq, "v_lb"), as_vector(ocp.v_ub, nq, "v_ub")
    u_lb, u_ub = as_vector(ocp.u_lb, nu, "u_lb"), as_vector(ocp.u_ub, nu, "u_ub")
    w_lb, w_ub = as_vector(ocp.w_lb, nw, "w_lb"), as_vector(ocp.w_ub, nw, "w_ub")

    # ---- initial conditions
    bound_init = fix_initial == "bounds"
    if ocp.q0 is not None:
        q0 = as_vector(ocp.q0, nq, "q0")
        value_or_row(rows, 0, 0.0, 0, q0, q0, bound_init, "q0")
    if ocp.v0 is not None:
        v0 = as_vector(ocp.v0, nq, "v0")
        value_or_row(rows, 0, 0.0, 1, v0, v0, bound_init, "v0")

    point_t = [k * h + tau for k, tau, _, _ in pts]
    layout = Layout(N=N, T=T, poly=poly, nq=nq, nu=nu, nw=nw, basis=B.tolist(),
                    state_idx=state_idx.tolist(), u_idx=u_idx.tolist(),
                    w_idx=[w.tolist() for w in w_idx], point_k=[p[0] for p in pts],
                    point_tau=[p[1] for p in pts], point_t=point_t,
                    point_kind=[p[2] for p in pts], point_half=[p[3] for p in pts],
                    at_grid=at_grid, q_names=list(ocp.q_names), u_names=list(ocp.u_names),
                    w_names=list(ocp.w_names))

    # ---- quadrature on a half interval [0, h/2] (shifted to each half)
    gx, gw = np.polynomial.legendre.leggauss(int(quad_points))
    qs = 0.25 * h * (gx + 1.0)  # nodes in [0, h/2]
    qw = 0.25 * h * gw
    f: Any = ca.SX(0)

    gap: list[np.ndarray] = []
    pts_of: dict[int, list[int]] = {}
    for p, (k, _, _, _) in enumerate(pts):
        pts_of.setdefault(k, []).append(p)

    for k in range(N):
        t_k = k * h
        # dynamics at the two collocation points, one per control half
        for s, frac in enumerate(COLLOCATION_S):
            tau = frac * h
            qk, vk, ak = ev(k, tau, 0), ev(k, tau, 1), ev(k, tau, 2)
            rhs = U[k][s] if ocp.dynamics is None else as_column(ocp.dynamics(qk, vk, U[k][s]))
            rows.add(ak - rhs, 0.0, 0.0, "dynamics")
        # continuity of position and velocity into the next interval
        if k + 1 < N:
            first = rows.count()
            rows.add(ev(k, h, 0) - ev(k + 1, 0.0, 0), 0.0, 0.0, "continuity q")
            rows.add(ev(k, h, 1) - ev(k + 1, 0.0, 1), 0.0, 0.0, "continuity qd")
            gap.append(np.arange(first, rows.count()))
        # control bounds
        for s in range(2):
            for j in range(nu):
                tighten(int(u_idx[k, s, j]), u_lb[j], u_ub[j])
        # running cost
        if ocp.running_cost is not None:
            for s in range(2):
                for tq, wq in zip(qs + 0.5 * s * h, qw, strict=True):
                    L = ocp.running_cost(ev(k, tq, 0), ev(k, tq, 1), U[k][s], t_k + tq)
                    f = f + wq * L
        # per-point: variable bounds, state bounds, path constraints, pairs, point cost
        for p in pts_of.get(k, []):  # the final grid point belongs to interval N-1
            _, tau, kind, s = pts[p]
            for j in range(nw):
                tighten(int(w_idx[p][j]), w_lb[j], w_ub[j])
            if ocp.state_bounds_at == "points" or kind == "grid":
                value_or_row(rows, k, tau, 0, q_lb, q_ub, True, "q bounds")
                value_or_row(rows, k, tau, 1, v_lb, v_ub, True, "qd bounds")
            qp, vp, up, wp, tp = ev(k, tau, 0), ev(k, tau, 1), U[k][s], W[p], point_t[p]
            f = f + add_point_terms(rows, ocp, kind, qp, vp, up, wp, tp)

    # state bounds at the grid points when no point sits there
    if not at_grid and ocp.state_bounds_at == "grid":
        for k in range(N):
            value_or_row(rows, k, 0.0, 0, q_lb, q_ub, True, "q bounds")
            value_or_row(rows, k, 0.0, 1, v_lb, v_ub, True, "qd bounds")
        value_or_row(rows, N - 1, h, 0, q_lb, q_ub, True, "q bounds")
        value_or_row(rows, N - 1, h, 1, v_lb, v_ub, True, "qd bounds")
    # path constraints at the grid points when no point sits there (no w: there is none)
    grid_pcs = [pc for pc in ocp.path_constraints if pc.where == "grid"]
    if not at_grid and grid_pcs:
        for k, tau, s in [(k, 0.0, 0) for k in range(N)] + [(N - 1, h, 1)]:
            qg, vg = ev(k, tau, 0), ev(k, tau, 1)
            for pc in grid_pcs:
                out = as_column(pc.fn(qg, vg, U[k][s], ca.SX(0, 1), k * h + tau))
                rows.add(out, as_vector(pc.lb, out.numel(), pc.name),
                         as_vector(pc.ub, out.numel(), pc.name), pc.name)

    # ---- terminal conditions and cost
    qT_, vT_ = ev(N - 1, h, 0), ev(N - 1, h, 1)
    if ocp.qT is not None:
        qT = as_vector(ocp.qT, nq, "qT")
        rows.add(qT_ - ca.DM(qT), 0.0, 0.0, "qT")
    if ocp.vT is not None:
        vT = as_vector(ocp.vT, nq, "vT")
        rows.add(vT_ - ca.DM(vT), 0.0, 0.0, "vT")
    for tc in ocp.terminal_constraints:
        out = as_column(tc.fn(qT_, vT_))
        n_out = out.numel()
        rows.add(out, as_vector(tc.lb, n_out, tc.name), as_vector(tc.ub, n_out, tc.name),
                 tc.name)
    q0_, v0_ = ev(0, 0.0, 0), ev(0, 0.0, 1)
    for bc in ocp.boundary_constraints:
        out = as_column(bc.fn(q0_, v0_, qT_, vT_))
        n_out = out.numel()
        rows.add(out, as_vector(bc.lb, n_out, bc.name), as_vector(bc.ub, n_out, bc.name),
                 bc.name)
    if ocp.terminal_cost is not None:
        f = f + ocp.terminal_cost(qT_, vT_)

    # ---- events at a given time
    for evc in ocp.events:
        p = layout.point_index(evc.t)
        k, tau, _, s = pts[p]
        out = as_column(evc.fn(ev(k, tau, 0), ev(k, tau, 1), U[k][s], W[p]))
        n_out = out.numel()
        rows.add(out, as_vector(evc.lb, n_out, evc.name), as_vector(evc.ub, n_out, evc.name),
                 evc.name)
    for pb in ocp.w_bounds:
        p = layout.point_index(pb.t)
        lo, hi = as_vector(pb.lb, nw, "PointVarBound.lb"), as_vector(pb.ub, nw, "PointVarBound.ub")
        for j in range(nw):
            tighten(int(w_idx[p][j]), -INF if np.isnan(lo[j]) else lo[j],
                    INF if np.isnan(hi[j]) else hi[j])

    # ---- initial guess: the posture held at rest, constant control, default point values
    qg = ocp.q_guess if ocp.q_guess is not None else (ocp.q0 if ocp.q0 is not None else 0.0)
    ug, wg = as_vector(ocp.u_guess, nu, "u_guess"), as_vector(ocp.w_guess, nw, "w_guess")
    Vh = np.vander(np.asarray(NODES["lagrange"]) * h, 4, increasing=True)
    for k in range(N):
        if callable(qg):  # interpolate the guessed path at 4 nodes (exact for cubics)
            vals = np.array([as_vector(qg(k * h + s * h), nq, "q_guess")
                             for s in NODES["lagrange"]])
            coef = np.linalg.solve(Vh, vals)
        else:
            coef = np.zeros((4, nq))
            coef[0] = as_vector(qg, nq, "q_guess")
        x0[state_idx[k]] = np.linalg.solve(B, coef)  # params with B @ params = coef
        x0[u_idx[k]] = ug
    for w in w_idx:
        x0[w] = wg
    x0 = np.clip(x0, lbx, ubx)  # fixed variables (q0, prescribed forces) at their values

    g = ca.vertcat(*rows.g) if rows.g else ca.SX(0, 1)
    lbg = np.concatenate(rows.lb) if rows.lb else np.zeros(0)
    ubg = np.concatenate(rows.ub) if rows.ub else np.zeros(0)
    comp_G = ca.vertcat(*rows.G) if rows.G else None
    comp_H = ca.vertcat(*rows.H) if rows.H else None

    return ProblemDef(
        name=name, family=family, x=x, f=f, g=g, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx, x0=x0,
        p=ocp.p, p0=None if ocp.p0 is None else np.asarray(ocp.p0, float),
        comp_G=comp_G, comp_H=comp_H, var_blocks=var_blocks(al, poly, nw),
        info={"collocation": layout.to_dict()},
        stages=stage_spec(poly, state_idx, u_idx, w_by_interval(pts, w_idx, N), gap,
                          bool(ocp.boundary_constraints)))
