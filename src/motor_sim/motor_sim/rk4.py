"""Classical fourth-order Runge-Kutta stepping for state equations outside the exact linear form.

Bond graphs with signal modulation (an MTF whose modulus is a signal, an MSe of a product or a
piecewise law, the ARSMC of Fig 16) give ``x' = f(x, u)`` with bilinear and piecewise terms, which
the matrix exponential of :mod:`motor_sim.integrator` cannot advance. This stepper holds the input
over the period (zero-order hold, as the plant does) and takes ``substeps`` equal RK4 steps:
global error O(h^4) with ``h = period / substeps`` for a smooth ``f``. Where ``f`` has a kink
(``sat``, a projection) the order drops locally to what the kink allows, and a discontinuous ``f``
(``sign``) chatters at the step rate as any fixed-step method does: use a boundary layer there.
Linear models keep the exact path; this one is only for what that path cannot take.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

METHOD = "classical Runge-Kutta (RK4), fixed step, input held over the period"
ORDER = 4


class _HasDerivative(Protocol):
    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray: ...


class RungeKutta4Stepper:
    """Advances ``x' = f(x, u)`` by ``period`` seconds with ``u`` held, in ``substeps`` RK4 steps.

    Parameters
    ----------
    eqs
        Anything with ``derivative(x, u) -> x'``, e.g. ``GeneralEquations``.
    period
        Step length in seconds (> 0).
    substeps
        RK4 steps per period (>= 1).
    """

    def __init__(self, eqs: _HasDerivative, period: float, substeps: int = 1) -> None:
        if not period > 0.0 or not np.isfinite(period):
            raise ValueError(f"period: must be a finite number > 0 s, got {period!r}")
        if substeps < 1:
            raise ValueError(f"substeps: must be >= 1, got {substeps!r}")
        self.eqs = eqs
        self.period = float(period)
        self.substeps = int(substeps)
        self.h = self.period / self.substeps
        self._f: Callable[[np.ndarray, np.ndarray], np.ndarray] = eqs.derivative

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one period from ``x`` with the input vector ``u`` held."""
        return rk4_steps(self._f, x, u, self.period, self.substeps)


def rk4_steps(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    u: np.ndarray,
    duration: float,
    steps: int,
) -> np.ndarray:
    """``x`` advanced by ``duration`` s in ``steps`` equal RK4 steps of ``x' = f(x, u)``."""
    h = duration / steps
    x = np.asarray(x, dtype=float)
    for _ in range(steps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
