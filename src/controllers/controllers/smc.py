"""Sliding mode control with equivalent control for ``J theta'' = u + d`` (paper eqs 4-9).

``e = theta - theta_d``, ``e' = theta' - theta_d'``, ``s = c e + e'`` and
``u = J (-c e' + theta_d'' - k sw(s))``, with ``sw`` the sign function or, to trade chattering
for a band ``|s| <~ phi``, ``sat(s/phi)`` or ``tanh(s/phi)``. The law is static: ``dt`` only
matters for the common hold/raise rules of :class:`~controllers.base.ControlLaw`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.base import ControlLaw, GainError, Gains, Measurement, Reference, clamp

BOUNDARY_LAYERS = ("sign", "sat", "tanh")


def switching(s: float, boundary_layer: str, width: float) -> float:
    """The switching function of ``s``: ``sign(s)`` (0 at 0), ``sat(s/phi)`` or ``tanh(s/phi)``."""
    if boundary_layer == "sign":
        return 0.0 if s == 0.0 else math.copysign(1.0, s)
    if boundary_layer == "sat":
        return clamp(s / width, -1.0, 1.0)
    if boundary_layer == "tanh":
        return math.tanh(s / width)
    raise ValueError(f"boundary_layer = {boundary_layer!r}: must be one of {list(BOUNDARY_LAYERS)}")


def sliding_surface(
    measurement: Measurement, reference: Reference, c: float
) -> tuple[float, float, float]:
    """``(e, e', s)`` with ``e = theta - theta_d``, ``e' = theta' - theta_d'``, ``s = c e + e'``."""
    e = measurement.theta - reference.theta
    e_dot = measurement.omega - reference.omega
    return e, e_dot, c * e + e_dot


def tracking_inputs(measurement: Measurement, reference: Reference) -> tuple[float, ...]:
    """What a tracking law reads: theta, theta' and theta_d, theta_d', theta_d''."""
    return (measurement.theta, measurement.omega, reference.theta, reference.omega, reference.accel)


@dataclass(frozen=True)
class SmcGains(Gains):
    """Gains of :class:`Smc`; defaults are the paper's Fig 13 example.

    Attributes
    ----------
    c
        Sliding-surface slope in 1/s, > 0 (Hurwitz).
    k
        Switching gain in rad/s^2, >= 0; must exceed ``|d|/J`` for sliding.
    inertia
        Model inertia J (effort s^2/rad; V s^2/rad for a voltage-driven motor), > 0.
    boundary_layer
        Switching function: ``"sign"`` (eq 9), or the boundary layer ``"sat"`` (sat(s/phi))
        or ``"tanh"`` (tanh(s/phi)), which trade chattering for a band ``|s| <~ phi``.
    boundary_width
        phi in the units of ``s`` (rad/s), > 0 (used by ``sat`` and ``tanh``).
    u_min, u_max
        Output clamp, ``u_min < u_max`` (infinite allowed).
    """

    c: float = 0.5
    k: float = 0.5
    inertia: float = 10.0
    boundary_layer: str = "sign"
    boundary_width: float = 0.05
    u_min: float = -math.inf
    u_max: float = math.inf

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first parameter out of its range."""
        super().validate()
        self._positive("c")
        self._nonnegative("k")
        self._positive("inertia")
        self._choice("boundary_layer", BOUNDARY_LAYERS)
        self._positive("boundary_width")
        self._ordered("u_min", "u_max")


class Smc(ControlLaw[SmcGains]):
    """Sliding mode controller of eq 9 (position tracking; needs theta, theta' and theta_d..'').

    Signals: ``e``, ``e_dot``, ``s``, ``u_unsat`` (eq 9) and ``u`` (clamped).
    """

    SIGNALS = ("e", "e_dot", "s", "u_unsat", "u")
    GAINS = SmcGains

    def _reset_state(self) -> None:
        pass

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return tracking_inputs(measurement, reference)

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        g = self._gains
        e, e_dot, s = sliding_surface(measurement, reference, g.c)
        u_unsat = g.inertia * (
            -g.c * e_dot + reference.accel - g.k * switching(s, g.boundary_layer, g.boundary_width)
        )
        u = clamp(u_unsat, g.u_min, g.u_max)
        return u, (e, e_dot, s, u_unsat, u)


__all__ = ["BOUNDARY_LAYERS", "GainError", "Smc", "SmcGains", "switching"]
