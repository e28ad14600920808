"""Reproduce casadi-fatrop's stall on a 10-stage toy OCP (issue 12; docs/solvers.md).

    PYTHONPATH=$PWD python scripts/fatrop_stall.py [--stages 4,5] [--log]

Prints Fatrop's own return flag (real Fatrop 1.1.8 through CasADi), Ipopt's from Fatrop's final
point, the inertia of the primal-dual system at that point (exact in the limit of the active
rows, and with Sigma on the central path), and what a double-precision replica of Fatrop's
Riccati inertia test says as Sigma of the active state-only rows grows. --log repeats the
Fatrop solve with its iteration log (the lg(rg) column is delta_w).
"""

from __future__ import annotations

import argparse

from robobench.fatrop_stall import (
    MU_FLOOR,
    condensed_hessian,
    diagnose,
    limit_reduced_min_eig,
    solve_toy,
    toy_ocp,
    true_inertia,
)
from robobench.solvers.casadi_fatrop import FATROP_STATUS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stages", default="4,5", help="stages with the circle (default 4,5)")
    ap.add_argument("--log", action="store_true", help="show Fatrop's iteration log")
    a = ap.parse_args()
    toy = toy_ocp(tuple(int(s) for s in a.stages.split(",")))
    fat = solve_toy(toy, "fatrop")
    print(f"fatrop: return_flag {fat['flag']} ({FATROP_STATUS.get(fat['flag'], ('?',))[0]}), "
          f"{fat['iterations']} iterations, f {fat['f']:.10f}")
    ipo = solve_toy(toy, "ipopt", fat["x"])
    dx = float(abs(ipo["x"] - fat["x"]).max())
    print(f"ipopt from fatrop's point: {ipo['flag']}, {ipo['iterations']} iterations, "
          f"f {ipo['f']:.10f}, max |x - x_fatrop| {dx:.1e}")
    lim = limit_reduced_min_eig(toy, fat["x"], fat["lam_g"])
    W, JE = condensed_hessian(toy, fat["x"], fat["lam_g"], MU_FLOOR)
    ti = true_inertia(W, JE)
    print(f"inertia at fatrop's point: Lagrangian Hessian on the null space of the equalities "
          f"and active rows: min eig {lim:.4f} (> 0: right inertia for every large Sigma); "
          f"with Sigma on the central path (mu {MU_FLOOR:.1e}): "
          f"(+{ti['positive']}, -{ti['negative']}) "
          f"for n {ti['n']}, m {ti['m']}: {'correct' if ti['correct'] else 'WRONG'}")
    print("double-precision replica of Fatrop's Riccati test, Sigma of the active rows scaled:")
    for d in diagnose(toy, fat["x"], fat["lam_g"]):
        verdict = ("passes" if d["riccati_passes"] else
                   f"INDEFINITE at stage {d['riccati_fails_at']}, passes from delta_w "
                   f"{d['delta_w_needed']:g}")
        print(f"  x{d['sigma_scale']:<8g} (Sigma max {d['sigma_max']:.1e}): {verdict}")
    if a.log:
        solve_toy(toy, "fatrop", options={"print_level": 5})


if __name__ == "__main__":
    main()
