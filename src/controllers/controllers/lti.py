"""A linear time-invariant controller ``u = C(s) (r - y)``, given as a transfer function.

The law that lets a controller designed with python-control (``servo_sim.interop.lti_gains``)
run as a servo-sim controller node. ``C(s)`` is discretised once, at ``sample_time`` (the plant
period), with scipy's ``cont2discrete``; each update then is ``u_k = C x_k + D e_k``,
``x_k+1 = A x_k + B e_k``: one sample per update, whatever ``dt`` is (lockstep runs update once
per period). The output is clamped to ``[u_min, u_max]`` without anti-windup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.base import ControlLaw, GainError, Gains, Measurement, Reference, clamp

FEEDBACK_CHANNELS = ("theta", "omega")
METHODS = ("tustin", "zoh", "backward_diff", "euler", "bilinear", "foh")


@dataclass(frozen=True)
class LtiGains(Gains):
    """Transfer function and options of :class:`Lti`.

    Attributes
    ----------
    numerator, denominator
        Coefficients of C(s) in descending powers of s (floats, ``1.0``); proper: the
        numerator has no more coefficients than the denominator, whose first is not 0.
    sample_time
        Discretisation step in s, > 0: the plant's period.
    method
        ``cont2discrete`` method: tustin, zoh, backward_diff, euler, bilinear or foh.
    feedback
        ``"theta"`` (position loop, e in rad) or ``"omega"`` (speed loop, e in rad/s).
    u_min, u_max
        Output clamp, ``u_min < u_max`` (infinite allowed).
    """

    numerator: Any = (1.0,)
    denominator: Any = (1.0,)
    sample_time: float = 1e-3
    method: str = "tustin"
    feedback: str = "theta"
    u_min: float = -math.inf
    u_max: float = math.inf

    def _coefficients(self, name: str) -> np.ndarray:
        value = getattr(self, name)
        try:
            array = np.asarray([float(v) for v in value], dtype=float)
        except (TypeError, ValueError):
            self._fail(name, value, "must be a list of real numbers")
        if array.size == 0 or not np.all(np.isfinite(array)):
            self._fail(name, value, "must be a non-empty list of finite numbers")
        return array

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first parameter out of its range."""
        super().validate()
        num, den = self._coefficients("numerator"), self._coefficients("denominator")
        if den[0] == 0.0:
            self._fail("denominator", self.denominator, "the first coefficient must not be 0")
        if num.size > den.size:
            self._fail("numerator", self.numerator, "C(s) must be proper (len <= denominator)")
        self._positive("sample_time")
        self._choice("method", METHODS)
        self._choice("feedback", FEEDBACK_CHANNELS)
        self._ordered("u_min", "u_max")

    def discrete(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the discretised controller."""
        from scipy import signal  # only an LTI controller needs it: others start without scipy

        num, den = self._coefficients("numerator"), self._coefficients("denominator")
        A, B, C, D = signal.tf2ss(num, den)
        Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), self.sample_time, self.method)
        return Ad, Bd, Cd, Dd


class Lti(ControlLaw[LtiGains]):
    """``u = C(z) e`` with ``e = r - y`` on the chosen feedback channel.

    Signals: ``r``, ``y``, ``e``, ``u_unsat`` and ``u``.
    """

    SIGNALS = ("r", "y", "e", "u_unsat", "u")
    GAINS = LtiGains

    def _reset_state(self) -> None:
        self._matrices = self._gains.discrete()
        self._x = np.zeros(self._matrices[0].shape[0])

    def _gains_changed(self, old: LtiGains) -> None:
        matrices = self._gains.discrete()
        if matrices[0].shape != self._matrices[0].shape:
            raise GainError("LtiGains: a new C(s) must keep the order (reset the controller)")
        self._matrices = matrices

    def _feedback(self, measurement: Measurement, reference: Reference) -> tuple[float, float]:
        if self._gains.feedback == "omega":
            return reference.omega, measurement.omega
        return reference.theta, measurement.theta

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return self._feedback(measurement, reference)

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        A, B, C, D = self._matrices
        r, y = self._feedback(measurement, reference)
        e = r - y
        u_unsat = float((C @ self._x)[0] + D[0, 0] * e)
        self._x = A @ self._x + B[:, 0] * e
        u = clamp(u_unsat, self._gains.u_min, self._gains.u_max)
        return u, (r, y, e, u_unsat, u)


__all__ = ["FEEDBACK_CHANNELS", "METHODS", "Lti", "LtiGains"]
