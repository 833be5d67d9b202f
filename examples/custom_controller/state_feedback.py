"""Position control by state feedback with integral action, a law of one's own for servo-sim.

``u = k_theta e + k_omega e_dot + i`` with ``e = theta_d - theta``, ``e_dot = omega_d - omega``
(the measured speed: nothing is differentiated) and ``i = k_i * integral(e dt)`` (a backward
rectangle on the measured dt), clamped to ``[-u_max, u_max]``. While the output is saturated in
the direction of the error the integral holds (conditional integration), so a large step does
not wind it up. The defaults place the closed-loop poles of the geared DC motor's first-order
model (0.718 rad/s per V, 14.3 ms: config/motor_sim.yaml) at -30 1/s, all three:
``tau s^3 + (1 + K k_omega) s^2 + K k_theta s + K k_i = tau (s + 30)^3``.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.base import ControlLaw, Gains, Measurement, Reference, clamp
from controllers.custom import gain


@dataclass(frozen=True)
class StateFeedbackGains(Gains):
    """Gains of :class:`StateFeedback`: each one a ROS parameter with this text and range."""

    k_theta: float = gain(54.0, "Angle error gain, V/rad.", 0.0, 1e4)
    k_omega: float = gain(0.4, "Speed error gain, V s/rad.", 0.0, 1e3)
    k_i: float = gain(540.0, "Integral gain, V/(rad s).", 0.0, 1e5)
    u_max: float = gain(12.0, "Output limit, V (> 0): the command stays in [-u_max, u_max].",
                        0.0, 1e3)  # fmt: skip

    def validate(self) -> None:
        """The ranges above hold for ROS already; here the rules a range cannot say."""
        super().validate()
        for name in ("k_theta", "k_omega", "k_i"):
            self._nonnegative(name)
        self._positive("u_max")


class StateFeedback(ControlLaw[StateFeedbackGains]):
    """``u = k_theta e + k_omega e_dot + k_i integral(e)``, clamped, with conditional integration.

    Signals: ``r``, ``y`` (theta_d, theta), ``e``, ``e_dot``, ``i``, ``u_unsat`` and ``u``;
    recorded as ``error``, ``error_rate``, ``i_term`` and ``command_unsaturated``.
    """

    SIGNALS = ("r", "y", "e", "e_dot", "i", "u_unsat", "u")
    GAINS = StateFeedbackGains

    def _reset_state(self) -> None:
        self._i = 0.0

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return measurement.theta, measurement.omega, reference.theta, reference.omega

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        g = self.gains
        e = reference.theta - measurement.theta
        e_dot = reference.omega - measurement.omega
        p = g.k_theta * e + g.k_omega * e_dot
        integrated = self._i + g.k_i * e * dt
        pushing = (p + integrated) * e > 0.0  # the output would move further the error's way
        if not (pushing and abs(p + integrated) > g.u_max):
            self._i = integrated
        u_unsat = p + self._i
        u = clamp(u_unsat, -g.u_max, g.u_max)
        return u, (reference.theta, measurement.theta, e, e_dot, self._i, u_unsat, u)
