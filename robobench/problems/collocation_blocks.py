"""The collocation built from one interval's expressions, mapped over the horizon.

Why: building every point's expressions on the global symbols and differentiating the whole
graph took 11 s at arm-two-walls:N=200 (issue 12). Here the expressions of one interval (its
dynamics defects, continuity into the next interval, the rows, pairs and costs at its points)
are written once in local symbols: an :class:`robobench.nlp_elements.Element` of two kinds,
the intervals 0..N-2 (with continuity) and the last one (with the final grid point). The
global f, g and pairs are those elements applied by ``Function.map`` to the interval's slice of
x, and the NLP differentiates the element once and maps its derivatives. The transcription is
the one of :mod:`.collocation_pointwise`, row for row and variable for variable (the tests
compare them); only the summation order of the cost differs (rounding).

The rows that are not per interval (initial conditions as rows, state bounds at grid points when
no point sits there, grid path constraints without grid points, terminal, boundary and event
constraints) are built on the global symbols as before: the NLP differentiates them globally.

The user's callables receive a symbolic time here; one that cannot (a Python branch on t)
raises, and :func:`transcribe_blocks` returns None so that the caller falls back to the
point-by-point construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from robobench.nlp import INF, ProblemDef, as_vector
from robobench.nlp_elements import Element, make_element
from robobench.problems.collocation_layout import (
    COLLOCATION_S,
    Allocation,
    add_point_terms,
    allocate,
    as_column,
    basis_matrix,
    e_row,
    initial_guess,
    local_points,
    make_layout,
    unit_param,
    var_blocks,
)
from robobench.problems.collocation_stages import stage_spec, w_by_interval

if TYPE_CHECKING:
    from robobench.problems.collocation import OCP


@dataclass
class _LocalRows:
    """Rows of one element kind, with bounds, filtered as the pointwise construction does
    (a row without any finite bound is dropped); pairs; and per-slot variable bounds."""

    g: list[ca.SX] = field(default_factory=list)
    lb: list[float] = field(default_factory=list)
    ub: list[float] = field(default_factory=list)
    G: list[ca.SX] = field(default_factory=list)
    H: list[ca.SX] = field(default_factory=list)

    def add(self, expr: Any, lb: Any, ub: Any, name: str = "") -> None:
        e = as_column(expr)
        n = e.numel()
        if n == 0:
            return
        lo = as_vector(lb, n, f"lb of {name or 'row'}")
        hi = as_vector(ub, n, f"ub of {name or 'row'}")
        for i in range(n):
            if np.isfinite(lo[i]) or np.isfinite(hi[i]):
                self.g.append(e[i])
                self.lb.append(float(lo[i]))
                self.ub.append(float(hi[i]))

    def pair(self, G: Any, H: Any, name: str = "") -> None:
        G, H = as_column(G), as_column(H)
        if G.numel() != H.numel():
            raise ValueError(f"complementarity {name!r}: G and H lengths differ")
        self.G += [G[i] for i in range(G.numel())]
        self.H += [H[i] for i in range(H.numel())]


@dataclass
class _Kind:
    """One element kind before placement: local symbols, slot indices, rows, cost."""

    element_z: ca.SX
    idx: np.ndarray  # (count, nz)
    rows: _LocalRows
    f: Any
    #: (slot, lo, hi): bounds on local variable slots, applied to every instance
    bounds: list[tuple[int, float, float]]
    t: ca.SX
    ks: list[int]


@dataclass
class _Ctx:
    ocp: OCP
    N: int
    h: float
    B: np.ndarray
    al: Allocation
    at_grid: bool
    qs: np.ndarray
    qw: np.ndarray
    lims: dict[str, np.ndarray]


def _interval_kind(c: _Ctx, ks: list[int], last: bool) -> _Kind:
    """The element of the intervals ``ks`` (all but the last, or the last)."""
    ocp, h, al = c.ocp, c.h, c.al
    nq, nu, nw = ocp.nq, ocp.nu, ocp.nw
    pts = local_points(ks[0], c.N, h, c.at_grid) if last else local_points(0, c.N, h, c.at_grid)
    if last:
        pts = [(0, tau, kind, s) for _, tau, kind, s in pts]
    n_loc = 4 * nq + 2 * nu + nw * len(pts) + (0 if last else 4 * nq)
    z = ca.SX.sym("z", n_loc)
    t = ca.SX.sym("t_k")
    Zk = ca.reshape(z[0:4 * nq], nq, 4).T
    C = _coef(Zk, c.B)
    off = 4 * nq
    U = [z[off:off + nu], z[off + nu:off + 2 * nu]]
    off += 2 * nu
    W = []
    for _ in pts:
        W.append(z[off:off + nw] if nw else ca.SX(0, 1))
        off += nw
    Cn = None if last else _coef(ca.reshape(z[off:off + 4 * nq], nq, 4).T, c.B)

    def ev(Cm: ca.SX, tau: float, der: int) -> ca.SX:
        return ca.mtimes(Cm.T, ca.DM(e_row(tau, der)))

    rows = _LocalRows()
    bounds: list[tuple[int, float, float]] = []
    for s, frac in enumerate(COLLOCATION_S):
        tau = frac * h
        qk, vk, ak = ev(C, tau, 0), ev(C, tau, 1), ev(C, tau, 2)
        rhs = U[s] if ocp.dynamics is None else as_column(ocp.dynamics(qk, vk, U[s]))
        rows.add(ak - rhs, 0.0, 0.0, "dynamics")
    if not last:
        rows.add(ev(C, h, 0) - ev(Cn, 0.0, 0), 0.0, 0.0, "continuity q")
        rows.add(ev(C, h, 1) - ev(Cn, 0.0, 1), 0.0, 0.0, "continuity qd")
    f: Any = ca.SX(0)
    if ocp.running_cost is not None:
        for s in range(2):
            for tq, wq in zip(c.qs + 0.5 * s * h, c.qw, strict=True):
                f = f + wq * ocp.running_cost(ev(C, tq, 0), ev(C, tq, 1), U[s], t + tq)
    lim = c.lims
    for p_loc, (_, tau, kind, s) in enumerate(pts):
        w0 = 4 * nq + 2 * nu + p_loc * nw
        for j in range(nw):
            bounds.append((w0 + j, lim["w_lb"][j], lim["w_ub"][j]))
        if ocp.state_bounds_at == "points" or kind == "grid":
            for der, lo, hi, name in ((0, lim["q_lb"], lim["q_ub"], "q bounds"),
                                      (1, lim["v_lb"], lim["v_ub"], "qd bounds")):
                _value_or_row(rows, bounds, c.B, C, tau, der, lo, hi, name, nq)
        qp, vp, up, wp, tp = ev(C, tau, 0), ev(C, tau, 1), U[s], W[p_loc], t + tau
        f = f + add_point_terms(rows, ocp, kind, qp, vp, up, wp, tp)
    for s in range(2):
        for j in range(nu):
            bounds.append((4 * nq + s * nu + j, lim["u_lb"][j], lim["u_ub"][j]))

    pts_of = al.pts_of()
    idx = []
    for k in ks:
        parts = [al.state_idx[k].reshape(-1), al.u_idx[k].reshape(-1)]
        parts += [al.w_idx[p] for p in pts_of.get(k, [])]
        if not last:
            parts.append(al.state_idx[k + 1].reshape(-1))
        idx.append(np.concatenate(parts))
    return _Kind(z, np.asarray(idx, np.int64).reshape(len(ks), n_loc), rows, f, bounds, t, ks)


def _coef(Z: ca.SX, B: np.ndarray | None) -> ca.SX:
    return Z if B is None else ca.mtimes(ca.DM(B), Z)


def _value_or_row(rows: _LocalRows, bounds: list[tuple[int, float, float]],
                  B: np.ndarray | None, C: ca.SX, tau: float, der: int, lo: np.ndarray,
                  hi: np.ndarray, name: str, nq: int) -> None:
    """lo <= q^(der)(t_k + tau) <= hi per coordinate: bounds on the local slot where the value
    is a single parameter, else rows (as the pointwise construction)."""
    i = unit_param(np.eye(4) if B is None else B, tau, der)
    expr = ca.mtimes(C.T, ca.DM(e_row(tau, der)))
    for j in range(nq):
        if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
            continue
        if i is not None:
            bounds.append((i * nq + j, lo[j], hi[j]))
        else:
            rows.add(expr[j], lo[j], hi[j], name)


class _Global:
    """Rows on the global symbols (the non-interval ones), with bounds and variable bounds."""

    def __init__(self, lbx: np.ndarray, ubx: np.ndarray) -> None:
        self.rows = _LocalRows()
        self.lbx, self.ubx = lbx, ubx

    def tighten(self, j: int, lo: float, hi: float) -> None:
        self.lbx[j] = max(self.lbx[j], lo)
        self.ubx[j] = min(self.ubx[j], hi)


def transcribe_blocks(ocp: OCP, N: int, poly: str = "standard", *, at_grid: bool = False,
                      quad_points: int = 4, fix_initial: str = "bounds", name: str = "ocp",
                      family: str = "traj") -> ProblemDef | None:
    """The collocation NLP of ``ocp`` built from mapped interval elements (module docstring),
    or None when a callable of the model refuses a symbolic time."""
    nq, nu, nw, T = ocp.nq, ocp.nu, ocp.nw, float(ocp.T)
    h = T / N
    B = basis_matrix(poly, h)
    Bloc = None if poly == "standard" else B
    al = allocate(N, nq, nu, nw, h, at_grid)
    gx, gw = np.polynomial.legendre.leggauss(int(quad_points))
    lims = {"q_lb": as_vector(ocp.q_lb, nq, "q_lb"), "q_ub": as_vector(ocp.q_ub, nq, "q_ub"),
            "v_lb": as_vector(ocp.v_lb, nq, "v_lb"), "v_ub": as_vector(ocp.v_ub, nq, "v_ub"),
            "u_lb": as_vector(ocp.u_lb, nu, "u_lb"), "u_ub": as_vector(ocp.u_ub, nu, "u_ub"),
            "w_lb": as_vector(ocp.w_lb, nw, "w_lb"), "w_ub": as_vector(ocp.w_ub, nw, "w_ub")}
    ctx = _Ctx(ocp, N, h, Bloc, al, at_grid, 0.25 * h * (gx + 1.0), 0.25 * h * gw, lims)
    try:
        kinds = ([_interval_kind(ctx, list(range(N - 1)), False)] if N > 1 else [])
        kinds.append(_interval_kind(ctx, [N - 1], True))
    except Exception:  # noqa: BLE001 - a callable that needs a numeric time (or a real
        # error in the model, which the point-by-point construction then raises itself)
        return None

    x = ca.SX.sym("x", al.n)
    p = ocp.p if ocp.p is not None else ca.SX(0, 1)
    glob = _Global(np.full(al.n, -INF), np.full(al.n, INF))

    def C(k: int) -> ca.SX:
        Z = ca.reshape(x[al.state_idx[k].reshape(-1).tolist()], nq, 4).T
        return _coef(Z, Bloc)

    def ev(k: int, tau: float, der: int) -> ca.SX:
        return ca.mtimes(C(k).T, ca.DM(e_row(tau, der)))

    def value_or_row(rows: _LocalRows, k: int, tau: float, der: int, lo: np.ndarray,
                     hi: np.ndarray, allow_bound: bool, label: str) -> None:
        i = unit_param(B, tau, der) if allow_bound else None
        expr = ev(k, tau, der)
        for j in range(nq):
            if not (np.isfinite(lo[j]) or np.isfinite(hi[j])):
                continue
            if i is not None:
                glob.tighten(int(al.state_idx[k, i, j]), lo[j], hi[j])
            else:
                rows.add(expr[j], lo[j], hi[j], label)

    # ---- rows before the intervals: initial conditions
    head = _LocalRows()
    bound_init = fix_initial == "bounds"
    if ocp.q0 is not None:
        q0 = as_vector(ocp.q0, nq, "q0")
        value_or_row(head, 0, 0.0, 0, q0, q0, bound_init, "q0")
    if ocp.v0 is not None:
        v0 = as_vector(ocp.v0, nq, "v0")
        value_or_row(head, 0, 0.0, 1, v0, v0, bound_init, "v0")
    # ---- the intervals
    elements: list[Element] = []
    g_parts: list[ca.SX] = [ca.vertcat(*head.g)] if head.g else []
    lbg, ubg = list(head.lb), list(head.ub)
    G_parts: list[ca.SX] = []
    H_parts: list[ca.SX] = []
    f_el: Any = ca.SX(0)
    row0, pair0 = len(head.g), 0
    for kd in kinds:
        cnt, ng, nc = len(kd.ks), len(kd.rows.g), len(kd.rows.G)
        el = make_element(kd.element_z, kd.idx, kd.t, np.asarray(kd.ks, float) * h, kd.f,
                          kd.rows.g, row0 + np.arange(cnt * ng).reshape(cnt, ng),
                          kd.rows.G, kd.rows.H, pair0 + np.arange(cnt * nc).reshape(cnt, nc))
        fs, g_e, G_e, H_e = el.apply(x, p)
        elements.append(el)
        f_el = f_el + fs
        g_parts.append(g_e)
        G_parts.append(G_e)
        H_parts.append(H_e)
        lbg += kd.rows.lb * cnt
        ubg += kd.rows.ub * cnt
        row0 += cnt * ng
        pair0 += cnt * nc
        for slot, lo, hi in kd.bounds:
            for j in kd.idx[:, slot]:
                glob.tighten(int(j), lo, hi)
    # ---- rows after the intervals (on the global symbols)
    tail = _LocalRows()
    layout = make_layout(al, N, T, poly, nq, nu, nw, B, at_grid,
                         (ocp.q_names, ocp.u_names, ocp.w_names))
    f_rest = _tail_rows(ocp, tail, glob, al, layout, N, h, nq, nw, at_grid, ev, value_or_row,
                        x)
    if tail.g:
        g_parts.append(ca.vertcat(*tail.g))
        lbg += tail.lb
        ubg += tail.ub

    qg = ocp.q_guess if ocp.q_guess is not None else (ocp.q0 if ocp.q0 is not None else 0.0)
    x0 = initial_guess(al, N, h, nq, nu, nw, B, qg, ocp.u_guess, ocp.w_guess)
    x0 = np.clip(x0, glob.lbx, glob.ubx)  # fixed variables (q0, prescribed forces)
    gap = []
    if N > 1:  # kind 0's local rows: dynamics (2 nq), continuity (2 nq), point rows
        gap = [elements[0].g_rows[i, 2 * nq:4 * nq] for i in range(N - 1)]
    stages = stage_spec(poly, al.state_idx, al.u_idx, w_by_interval(al.pts, al.w_idx, N), gap,
                        bool(ocp.boundary_constraints))
    G = ca.vertcat(*G_parts) if G_parts else ca.SX(0, 1)
    H = ca.vertcat(*H_parts) if H_parts else ca.SX(0, 1)
    return ProblemDef(
        name=name, family=family, x=x, f=f_el + f_rest,
        g=ca.vertcat(*g_parts) if g_parts else ca.SX(0, 1),
        lbg=np.asarray(lbg, float), ubg=np.asarray(ubg, float), lbx=glob.lbx, ubx=glob.ubx,
        x0=x0, p=ocp.p, p0=None if ocp.p0 is None else np.asarray(ocp.p0, float),
        comp_G=G if G.numel() else None, comp_H=H if H.numel() else None,
        var_blocks=var_blocks(al, poly, nw), info={"collocation": layout.to_dict()},
        elements=elements, f_rest=f_rest, stages=stages)


def _tail_rows(ocp: OCP, rows: _LocalRows, glob: _Global, al: Allocation, layout: Any,
               N: int, h: float, nq: int, nw: int, at_grid: bool, ev: Any, value_or_row: Any,
               x: ca.SX) -> Any:
    """The rows after the intervals, in the pointwise construction's order; returns the
    terminal cost (the part of f outside the elements)."""
    lim_q = (as_vector(ocp.q_lb, nq, "q_lb"), as_vector(ocp.q_ub, nq, "q_ub"))
    lim_v = (as_vector(ocp.v_lb, nq, "v_lb"), as_vector(ocp.v_ub, nq, "v_ub"))
    if not at_grid and ocp.state_bounds_at == "grid":
        for k, tau in [(k, 0.0) for k in range(N)] + [(N - 1, h)]:
            value_or_row(rows, k, tau, 0, *lim_q, True, "q bounds")
            value_or_row(rows, k, tau, 1, *lim_v, True, "qd bounds")

    def U(k: int, s: int) -> ca.SX:
        return x[al.u_idx[k, s].tolist()]

    grid_pcs = [pc for pc in ocp.path_constraints if pc.where == "grid"]
    if not at_grid and grid_pcs:
        for k, tau, s in [(k, 0.0, 0) for k in range(N)] + [(N - 1, h, 1)]:
            qg, vg = ev(k, tau, 0), ev(k, tau, 1)
            for pc in grid_pcs:
                out = as_column(pc.fn(qg, vg, U(k, s), ca.SX(0, 1), k * h + tau))
                rows.add(out, as_vector(pc.lb, out.numel(), pc.name),
                         as_vector(pc.ub, out.numel(), pc.name), pc.name)
    qT_, vT_ = ev(N - 1, h, 0), ev(N - 1, h, 1)
    if ocp.qT is not None:
        rows.add(qT_ - ca.DM(as_vector(ocp.qT, nq, "qT")), 0.0, 0.0, "qT")
    if ocp.vT is not None:
        rows.add(vT_ - ca.DM(as_vector(ocp.vT, nq, "vT")), 0.0, 0.0, "vT")
    for tc in ocp.terminal_constraints:
        out = as_column(tc.fn(qT_, vT_))
        rows.add(out, as_vector(tc.lb, out.numel(), tc.name),
                 as_vector(tc.ub, out.numel(), tc.name), tc.name)
    q0_, v0_ = ev(0, 0.0, 0), ev(0, 0.0, 1)
    for bc in ocp.boundary_constraints:
        out = as_column(bc.fn(q0_, v0_, qT_, vT_))
        rows.add(out, as_vector(bc.lb, out.numel(), bc.name),
                 as_vector(bc.ub, out.numel(), bc.name), bc.name)
    f_rest: Any = ca.SX(0)
    if ocp.terminal_cost is not None:
        f_rest = f_rest + ocp.terminal_cost(qT_, vT_)
    pts = al.pts
    for evc in ocp.events:
        p = layout.point_index(evc.t)
        k, tau, _, s = pts[p]
        W = x[al.w_idx[p].tolist()] if nw else ca.SX(0, 1)
        out = as_column(evc.fn(ev(k, tau, 0), ev(k, tau, 1), U(k, s), W))
        rows.add(out, as_vector(evc.lb, out.numel(), evc.name),
                 as_vector(evc.ub, out.numel(), evc.name), evc.name)
    for pb in ocp.w_bounds:
        p = layout.point_index(pb.t)
        lo = as_vector(pb.lb, nw, "PointVarBound.lb")
        hi = as_vector(pb.ub, nw, "PointVarBound.ub")
        for j in range(nw):
            glob.tighten(int(al.w_idx[p][j]), -INF if np.isnan(lo[j]) else lo[j],
                         INF if np.isnan(hi[j]) else hi[j])
    return f_rest
