"""Penalty and multiplier update rules of the outer loop.

``nw`` (default): the practical augmented Lagrangian of Nocedal & Wright, *Numerical
Optimization* (2nd ed., 2006), Algorithm 17.4, which is LANCELOT's rule (Conn, Gould & Toint,
1992). With ``mu0 = 10``, ``omega0 = 1/mu0``, ``eta0 = mu0^-0.1``, after each inner solve:

- ``||c - s|| <= eta_k`` (feasible enough): ``lam <- lam - mu (c - s)``,
  ``eta <- eta / mu^0.9``, ``omega <- omega / mu``;
- otherwise: ``mu <- 10 mu``, ``eta <- mu^-0.1``, ``omega <- 1/mu`` (lam kept).

``algencan``: the rule of ALGENCAN (Birgin & Martínez, *Practical Augmented Lagrangian Methods
for Constrained Optimization*, SIAM 2014, Algorithm 4.1): multipliers are always updated and
safeguarded (clipped to ``[-lam_max, lam_max]``); the penalty is multiplied by 10 only when
``V_k > 0.5 V_{k-1}`` with ``V = max(||c_eq||, ||min(-c_in, lam/mu)||)``. With slacks and the
magic step, ``c - s`` *is* that measure: for an inequality row ``c <= 0`` the magic step gives
``c - s = max(c, lam/mu) = -min(-c, -lam/mu)``, the ALGENCAN multiplier being ``-lam`` in the
sign used here. ``mu0 = max(1e-8, min(10 max(1, |f(x0)|) / max(1, 1/2 ||c(x0)||^2), 1e8))``
(ALGENCAN's default initial penalty, Birgin & Martínez 2014), where ``||c(x0)||`` is the
violation at the start.
The subproblem tolerance starts at ``sqrt(omega*)`` and shrinks by 10 per outer iteration.

In both rules ``omega_k >= omega*`` and ``eta_k >= eta*``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PENALTY_RULES = ("nw", "algencan")


@dataclass
class Update:
    """The rule's decision after one inner solve."""

    lam: np.ndarray
    mu: float
    omega: float
    eta: float
    increased: bool


class PenaltyRule:
    """Holds mu, omega, eta and decides their update from the feasibility measure."""

    name = ""
    #: penalty growth factor (Nocedal & Wright's and ALGENCAN's 10)
    GROWTH = 10.0

    def __init__(self, omega_star: float, eta_star: float, lam_max: float = 1e20,
                 omega0: float = 0.0, omega_factor: float = 0.0):
        self.omega_star = omega_star
        self.eta_star = eta_star
        self.lam_max = lam_max
        #: subproblem tolerance after a start or a penalty increase, and its reduction
        #: after a multiplier update; 0 = the rule's own (nw: 1/mu and 1/mu)
        self.omega0 = omega0
        self.omega_factor = omega_factor
        self.mu = self.omega = self.eta = math.nan

    def start(self, mu0: float, f0: float, infeas0: float) -> tuple[float, float, float]:
        raise NotImplementedError

    def update(self, rnorm: float, lam: np.ndarray, lam_first_order: np.ndarray) -> Update:
        raise NotImplementedError

    def at_final_tolerances(self) -> bool:
        return self.omega <= self.omega_star and self.eta <= self.eta_star

    def _clip(self, lam: np.ndarray) -> np.ndarray:
        return np.clip(lam, -self.lam_max, self.lam_max)


class NocedalWright(PenaltyRule):
    """Nocedal & Wright Algorithm 17.4 / LANCELOT (module docstring)."""

    name = "nw"
    #: the initial penalty of Nocedal & Wright and LANCELOT (the solver's defaults for the
    #: newton inner solver differ: outer.py ``NEWTON_SCHEDULE``)
    DEFAULT_MU0 = 10.0

    def start(self, mu0: float, f0: float, infeas0: float) -> tuple[float, float, float]:
        self.mu = mu0 if mu0 > 0 else self.DEFAULT_MU0
        self.mu_start = self.mu
        self.omega = max(self._omega_restart(), self.omega_star)
        self.eta = max(self.mu ** -0.1, self.eta_star)
        return self.mu, self.omega, self.eta

    def update(self, rnorm: float, lam: np.ndarray, lam_first_order: np.ndarray) -> Update:
        if rnorm <= self.eta:
            lam = self._clip(lam_first_order)
            self.eta = max(self.eta / self.mu ** 0.9, self.eta_star)
            factor = self.omega_factor or 1.0 / self.mu
            self.omega = max(self.omega * factor, self.omega_star)
            increased = False
        else:
            self.mu *= self.GROWTH
            self.eta = max(self.mu ** -0.1, self.eta_star)
            self.omega = max(self._omega_restart(), self.omega_star)
            increased = True
        return Update(lam, self.mu, self.omega, self.eta, increased)

    def _omega_restart(self) -> float:
        """omega after a start or a penalty increase: ``omega0 mu0 / mu`` (Nocedal & Wright:
        ``omega0 = 1/mu0``, i.e. ``1/mu``), so that a larger penalty asks for a more accurate
        subproblem and an increase never leaves the inner solver nothing to do."""
        return (self.omega0 or 1.0 / self.mu_start) * self.mu_start / self.mu


class Algencan(PenaltyRule):
    """ALGENCAN's safeguarded rule (module docstring)."""

    name = "algencan"
    #: decrease of V required to keep the penalty (Birgin & Martínez's tau)
    TAU = 0.5
    #: subproblem tolerance reduction per outer iteration
    OMEGA_FACTOR = 0.1

    def __init__(self, omega_star: float, eta_star: float, lam_max: float = 1e20):
        super().__init__(omega_star, eta_star, lam_max)
        self.v_prev: float | None = None

    def start(self, mu0: float, f0: float, infeas0: float) -> tuple[float, float, float]:
        if mu0 > 0:
            self.mu = mu0
        else:
            f0 = f0 if math.isfinite(f0) else 1.0
            self.mu = max(1e-8, min(10.0 * max(1.0, abs(f0)) / max(1.0, infeas0), 1e8))
        self.omega = max(math.sqrt(self.omega_star), self.omega_star)
        self.eta = self.eta_star
        return self.mu, self.omega, self.eta

    def update(self, rnorm: float, lam: np.ndarray, lam_first_order: np.ndarray) -> Update:
        lam = self._clip(lam_first_order)
        increased = self.v_prev is not None and rnorm > self.TAU * self.v_prev
        if increased:
            self.mu *= self.GROWTH
        self.v_prev = rnorm
        self.omega = max(self.OMEGA_FACTOR * self.omega, self.omega_star)
        return Update(lam, self.mu, self.omega, self.eta, increased)


def make_rule(name: str, omega_star: float, eta_star: float, lam_max: float,
              omega0: float = 0.0, omega_factor: float = 0.0) -> PenaltyRule:
    if name == "nw":
        return NocedalWright(omega_star, eta_star, lam_max, omega0, omega_factor)
    if name == "algencan":
        return Algencan(omega_star, eta_star, lam_max)
    raise ValueError(f"unknown penalty rule {name!r}")
