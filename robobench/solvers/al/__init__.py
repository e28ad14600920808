"""robobench's augmented Lagrangian solver (see solver.py and docs/al.md)."""

from robobench.solvers.al.solver import ALSolver

__all__ = ["ALSolver"]
