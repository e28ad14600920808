"""Why Fatrop stalls near solutions of OCPs with active state-only inequalities (issue 12).

A 10-stage toy OCP reproduces what casadi-fatrop does on arm-two-walls: Fatrop 1.1.8 (through
CasADi 3.8.2) reaches the local solution, then adds an inertia correction delta_w of 2-160 at
every iteration once the barrier parameter is at its floor (2.5e-9), so that it cannot reduce
the dual infeasibility below 1e-7 and stops at an "acceptable" point or at max_iter.

This module holds the toy (:func:`toy_ocp`), real solves of it through CasADi
(:func:`solve_toy`), the true inertia of the primal-dual system Fatrop factors at a given
iterate (:func:`true_inertia`), and a replica of Fatrop's Riccati inertia test
(:func:`riccati_test`, after fatrop's ``aug_system_solver.cpp``), so that the script
``scripts/fatrop_stall.py`` and ``tests/test_fatrop_stall.py`` can show, with numbers, that the
matrix has the right inertia while a double-precision Riccati recursion with the inequality rows
condensed as ``G_I' Sigma G_I`` (as Fatrop does) reports it indefinite once Sigma of an active
state-only row is about 1e17. docs/solvers.md has the finding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: Fatrop 1.1.8's check_reg: every diagonal entry of a Cholesky factor must be >= this
CHECK_REG = 1e-8
#: the barrier parameter at which Fatrop's log shows the stall (its floor, 2.5e-9)
MU_FLOOR = 10**-8.6
#: an inequality row is active at a solution when its multiplier exceeds this
ACTIVE_LAM = 1e-6
N_TOY = 10
CENTRE = np.array([1.0, 0.05])
RADIUS = 0.5


@dataclass
class ToyOcp:
    """The toy as CasADi expressions plus its stage layout (Fatrop's manual structure)."""

    w: Any
    f: Any
    g: Any
    lbg: np.ndarray
    ubg: np.ndarray
    ng: list[int]
    x_idx: list[list[int]]
    u_idx: list[list[int]]
    gap_rows: list[list[int]]
    path_rows: list[list[int]]

    def start(self) -> np.ndarray:
        """The start used throughout: a straight line below the obstacle."""
        x0 = np.zeros(self.w.numel())
        for k, xi in enumerate(self.x_idx):
            x0[xi] = [2.0 * k / N_TOY, -0.3]
        return x0


def toy_ocp(obstacle_stages: tuple[int, ...] = (4, 5)) -> ToyOcp:
    """x_{k+1} = x_k + u_k in 2-D, x_0 = 0, x_N = (2, 0), x_5[1] = 0.3, min sum |u_k|^2, and
    the circle |x_k - c|^2 >= r^2 (a state-only inequality) at ``obstacle_stages``.

    With the circle at stages 4 and 5 both rows are active at the solution Fatrop reaches
    (f 0.5955868)
    with it at 3, 4, 5 Fatrop converges (the cancellation below stays small)."""
    import casadi as ca

    X = [ca.SX.sym(f"x{k}", 2) for k in range(N_TOY + 1)]
    U = [ca.SX.sym(f"u{k}", 2) for k in range(N_TOY)]
    w, g, lb, ub, ng = [], [], [], [], []
    x_idx, u_idx, gap_rows, path_rows = [], [], [], []
    f = 0
    col = row = 0
    for k in range(N_TOY + 1):
        w.append(X[k])
        x_idx.append([col, col + 1])
        col += 2
        if k < N_TOY:
            w.append(U[k])
            u_idx.append([col, col + 1])
            col += 2
            f += ca.sumsqr(U[k])
            g.append(X[k + 1] - (X[k] + U[k]))
            lb += [0, 0]
            ub += [0, 0]
            gap_rows.append([row, row + 1])
            row += 2
        else:
            u_idx.append([])
        rows = []
        if k == 0:
            rows.append((X[0], [0, 0], [0, 0]))
        if k == N_TOY:
            rows.append((X[N_TOY] - ca.DM([2, 0]), [0, 0], [0, 0]))
        if k == N_TOY // 2:
            rows.append((X[k][1] - 0.3, [0.0], [0.0]))
        if k in obstacle_stages:
            rows.append((ca.sumsqr(X[k] - CENTRE), [RADIUS**2], [np.inf]))
        cnt = 0
        for e, lo, hi in rows:
            g.append(e)
            lb += lo
            ub += hi
            cnt += int(e.numel())
        path_rows.append(list(range(row, row + cnt)))
        row += cnt
        ng.append(cnt)
    return ToyOcp(ca.vertcat(*w), f, ca.vertcat(*g), np.array(lb, float), np.array(ub, float),
                  ng, x_idx, u_idx, gap_rows, path_rows)


def solve_toy(toy: ToyOcp, solver: str, x0: np.ndarray | None = None,
              options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One real solve through CasADi's nlpsol (``fatrop`` with the manual stage structure, or
    ``ipopt``): x, lam_g, f, the solver's own flag and iteration count."""
    import casadi as ca

    from robobench.solvers.casadi_fatrop import fatrop_flag

    o: dict[str, Any] = {"print_time": False}
    if solver == "fatrop":
        o.update({"structure_detection": "manual", "N": N_TOY, "nx": [2] * (N_TOY + 1),
                  "nu": [2] * N_TOY + [0], "ng": toy.ng,
                  "fatrop": {"print_level": 0, "tol": 1e-8, "max_iter": 300, **(options or {})}})
    else:
        o["ipopt"] = {"print_level": 0, "tol": 1e-8, "sb": "yes", **(options or {})}
    S = ca.nlpsol("toy", solver, {"x": toy.w, "f": toy.f, "g": toy.g}, o)
    R = S(x0=toy.start() if x0 is None else x0, lbg=toy.lbg, ubg=toy.ubg)
    st = S.stats()
    flag = fatrop_flag(st) if solver == "fatrop" else st.get("return_status")
    return {"x": np.array(R["x"]).ravel(), "lam_g": np.array(R["lam_g"]).ravel(),
            "f": float(R["f"]), "flag": flag, "iterations": int(st["iter_count"]),
            "success": bool(st.get("success"))}


def _derivatives(toy: ToyOcp, x: np.ndarray, lam: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import casadi as ca

    lag = toy.f + ca.dot(ca.DM(lam), toy.g)
    H = np.array(ca.Function("h", [toy.w], [ca.hessian(lag, toy.w)[0]])(x))
    J = np.array(ca.Function("j", [toy.w], [ca.jacobian(toy.g, toy.w)])(x))
    gv = np.array(ca.Function("gv", [toy.w], [toy.g])(x)).ravel()
    return H, J, gv


def condensed_hessian(toy: ToyOcp, x: np.ndarray, lam: np.ndarray, mu: float = MU_FLOOR,
                      sigma_scale: float = 1.0,
                      derivatives: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Fatrop's condensed Hessian H + G_I' Sigma G_I (pd_solver_orig.cpp: slacks and bound
    duals eliminated) and the equality Jacobian. Sigma = z / s with z = -lam (lower bounds
    only); s = mu / z for the active rows (the central path), the residual g - lb for the
    others. ``sigma_scale`` multiplies Sigma of the active rows (Fatrop's own s, z are not
    exposed through CasADi). ``derivatives``: (H, J, g) at (x, lam) when the caller has
    them (diagnose condenses one point at several scales)."""
    H, J, gv = derivatives if derivatives is not None else _derivatives(toy, x, lam)
    eq = toy.lbg == toy.ubg
    W = H.copy()
    for r in np.flatnonzero(~eq):
        z = max(-lam[r], 1e-300)
        s = gv[r] - toy.lbg[r]
        sig = z / s if s > 1e-5 else sigma_scale * z * z / mu
        W += sig * np.outer(J[r], J[r])
    return W, J[eq]


def null_space(A: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """An orthonormal basis of A's null space: the right singular vectors whose singular
    values are not above the absolute ``tol``."""
    _, sv, vt = np.linalg.svd(A)
    return vt[int(np.sum(sv > tol)):].T


def true_inertia(W: np.ndarray, JE: np.ndarray) -> dict[str, Any]:
    """Inertia of [W JE'; JE 0] and the smallest eigenvalue of the reduced Hessian."""
    n, m = W.shape[0], JE.shape[0]
    ev = np.linalg.eigvalsh(np.block([[W, JE.T], [JE, np.zeros((m, m))]]))
    Z = null_space(JE)
    red = np.linalg.eigvalsh(Z.T @ W @ Z)
    return {"positive": int(np.sum(ev > 0)), "negative": int(np.sum(ev < 0)), "n": n, "m": m,
            "correct": int(np.sum(ev > 0)) == n and int(np.sum(ev < 0)) == m,
            "reduced_min_eig": float(red.min())}


def _eliminate_on_controls(G: np.ndarray, nu: int, tol: float
                           ) -> tuple[list[int], list[int], list[int], np.ndarray]:
    """Gaussian elimination with full pivoting restricted to the first nu columns (Fatrop's
    lu_fact_transposed): pivot rows, pivot columns, the rows left (state-only), reduced G."""
    G = G.copy()
    rows, cols = list(range(G.shape[0])), list(range(nu))
    prow, pcol = [], []
    while rows and cols:
        sub = np.abs(G[np.ix_(rows, cols)])
        if sub.max() < tol:
            break
        i, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
        pi, pj = rows[i], cols[j]
        for r in rows:
            if r != pi:
                G[r] -= G[r, pj] / G[pi, pj] * G[pi]
        rows.remove(pi)
        cols.remove(pj)
        prow.append(pi)
        pcol.append(pj)
    return prow, pcol, rows, G


def riccati_test(stages: list[dict[str, Any]], delta_w: float = 0.0,
                 lu_tol: float = 1e-5) -> tuple[bool, Any]:
    """Fatrop's backward Riccati recursion as an inertia test (aug_system_solver.cpp, no
    delta_c). Per stage k (u first, then x): W_k + [B A]' P_{k+1} [B A] + delta_w I; the path
    equalities and the state-only rows propagated from stage k+1 are eliminated on the
    controls, and rows without a control pivot are propagated to stage k-1; the reduced
    control block must have a Cholesky factor with diagonal >= CHECK_REG; finally P_0 on the
    x_0 left free.

    ``stages[k]``: nu, nx, W ((nu+nx) square), Geq (rows x (nu+nx)), BA (x_{k+1} = BA [u; x],
    k < K-1). Returns (passes, failing stage or None)."""
    P = np.zeros((0, 0))
    Hh = np.zeros((0, 0))
    for k in range(len(stages) - 1, -1, -1):
        s = stages[k]
        nu, nx = s["nu"], s["nx"]
        W = s["W"] + delta_w * np.eye(nu + nx)
        blocks = [s["Geq"]]
        if k < len(stages) - 1:
            W = W + s["BA"].T @ P @ s["BA"]
            if Hh.shape[0]:
                blocks.append(Hh @ s["BA"])
        G = np.vstack(blocks)
        prow, pcol, rest, Ge = _eliminate_on_controls(G, nu, lu_tol)
        free_u = [j for j in range(nu) if j not in pcol]
        keep = free_u + list(range(nu, nu + nx))
        T = np.zeros((nu + nx, len(keep)))
        for c, j in enumerate(keep):
            T[j, c] = 1.0
            if prow:
                T[pcol, c] = -np.linalg.solve(Ge[np.ix_(prow, pcol)], Ge[prow, j])
        Wr = T.T @ W @ T
        nb = len(free_u)
        Hh = (Ge[rest] @ T)[:, nb:] if rest else np.zeros((0, nx))
        if nb:
            R = Wr[:nb, :nb]
            try:
                L = np.linalg.cholesky(R)
            except np.linalg.LinAlgError:
                return False, k
            if np.any(np.diag(L) < CHECK_REG):
                return False, k
            P = Wr[nb:, nb:] - Wr[nb:, :nb] @ np.linalg.solve(R, Wr[:nb, nb:])
        else:
            P = Wr
        P = (P + P.T) / 2
    if Hh.shape[0]:
        Z = null_space(Hh, lu_tol)
        P = Z.T @ P @ Z
    if P.size and np.linalg.eigvalsh(P).min() <= CHECK_REG**2:
        return False, "x0"
    return True, None


def toy_stages(toy: ToyOcp, W: np.ndarray, J: np.ndarray) -> list[dict[str, Any]]:
    """The toy's condensed system cut into Fatrop's stages (u first, then x)."""
    eq = toy.lbg == toy.ubg
    out = []
    for k in range(N_TOY + 1):
        idx = toy.u_idx[k] + toy.x_idx[k]
        erows = [r for r in toy.path_rows[k] if eq[r]]
        d = {"nu": len(toy.u_idx[k]), "nx": 2, "W": W[np.ix_(idx, idx)],
             "Geq": J[np.ix_(erows, idx)] if erows else np.zeros((0, len(idx)))}
        if k < N_TOY:
            d["BA"] = -J[np.ix_(toy.gap_rows[k], idx)]  # rows x_{k+1} - (x_k + u_k)
        out.append(d)
    return out


def limit_reduced_min_eig(toy: ToyOcp, x: np.ndarray, lam: np.ndarray,
                          active_tol: float = ACTIVE_LAM) -> float:
    """Smallest eigenvalue of the Lagrangian Hessian on the null space of the equalities and
    the active rows: the reduced Hessian of the condensed system in the limit Sigma -> inf.
    Positive means the condensed system has the right inertia for every Sigma large enough
    (the barrier terms only add positive semidefinite terms), whatever Fatrop's slacks are."""
    H, J, _ = _derivatives(toy, x, lam)
    eq = toy.lbg == toy.ubg
    act = np.flatnonzero(~eq & (np.abs(lam) > active_tol))
    Z = null_space(np.vstack([J[eq], J[act]]))
    return float(np.linalg.eigvalsh(Z.T @ H @ Z).min())


def diagnose(toy: ToyOcp, x: np.ndarray, lam: np.ndarray, mu: float = MU_FLOOR,
             scales: tuple[float, ...] = (1.0, 1e4, 1e8, 1e9, 1e10)) -> list[dict[str, Any]]:
    """At (x, lam): the Riccati replica's verdict (in double precision) for Sigma of the active
    rows at ``scales`` times its central-path value z^2/mu, with the smallest delta_w (of a
    decade grid) that makes it pass, and the largest Sigma. (At Sigma >= 1e16 a dense
    eigensolver is no arbiter either: the exact statement is limit_reduced_min_eig.)"""
    derivs = _derivatives(toy, x, lam)
    J = derivs[1]
    act = (toy.lbg != toy.ubg) & (np.abs(lam) > ACTIVE_LAM)
    out = []
    for sc in scales:
        W, _ = condensed_hessian(toy, x, lam, mu, sc, derivs)
        stages = toy_stages(toy, W, J)
        ok, where = riccati_test(stages)
        need = 0.0
        if not ok:
            need = next((float(d) for d in 10.0 ** np.arange(-4, 7)
                         if riccati_test(stages, float(d))[0]), float("inf"))
        out.append({"sigma_scale": sc, "sigma_max": float(np.max(sc * lam[act] ** 2 / mu)),
                    "riccati_passes": ok, "riccati_fails_at": where, "delta_w_needed": need})
    return out
