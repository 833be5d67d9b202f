"""Parallel PID with a filtered derivative, output clamp and anti-windup (paper section 3, Fig 9).

``u = kp e + i + d`` with ``e = r - y``, ``i`` the integral term (kept in command units, so a
change of ``ki`` does not bump the output) and ``d`` the derivative term through
``kd s / (T s + 1)``. The filter is discretised exactly for an input that is linear between
samples (first-order hold): ``a = exp(-dt/T)``, ``x_k = a x_{k-1} + (1 - a)(e_k - e_{k-1})/dt``;
``T = 0`` gives the plain backward difference. The integral is a backward rectangle
``i_k = i_{k-1} + ki dt e_k`` on the measured ``dt``. The filter's state at the first sample is
an explicit choice (``derivative_filter_start``): charged to the first input (no derivative kick,
the block PID) or at rest (the kick ``kd e(0)/T`` of a continuous PID switched on from rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.base import NAN, ControlLaw, GainError, Gains, Measurement, Reference, clamp

ANTIWINDUP_MODES = ("back_calculation", "conditional", "none")
DERIVATIVE_SOURCES = ("error", "measurement")
FEEDBACK_CHANNELS = ("tach_voltage", "omega", "theta")
DERIVATIVE_FILTER_STARTS = ("charged", "rest")


@dataclass(frozen=True)
class PidGains(Gains):
    """Gains and options of :class:`Pid`; units follow the feedback channel (V, rad/s or rad).

    Attributes
    ----------
    kp, ki, kd
        Proportional (u/e), integral (u/(e s)) and derivative (u s/e) gains, finite, >= 0.
        Defaults ``kp = 1``, ``kd = 0.01`` as in the paper's Fig 10 (which varies ``ki``).
    derivative_time_constant
        T of the derivative low-pass ``kd s/(T s + 1)`` in s, >= 0 (paper: 1 ms; 0 = unfiltered).
    derivative_on
        ``"error"`` or ``"measurement"`` (``d = -kd dy/dt``: no kick on a reference step).
    derivative_filter_start
        State of the derivative low-pass at the first sample: ``"charged"`` (its input has
        always been the first value: no derivative at t = 0, the block PID) or ``"rest"``
        (zero, as a continuous PID switched on from rest: the input's jump from 0 gives the
        kick ``kd x(0)/T``, decaying with T; needs T > 0).
    u_min, u_max
        Output clamp, ``u_min < u_max`` (infinite allowed).
    antiwindup
        ``"back_calculation"``, ``"conditional"`` (conditional integration) or ``"none"``.
    tracking_time_constant
        Back-calculation time constant Tt in s, > 0; ``None`` picks ``sqrt(Ti Td)`` (Astrom),
        or ``Ti`` when ``kd = 0``, with ``Ti = kp/ki`` and ``Td = kd/kp``.
    i_min, i_max
        Clamp of the integral term (command units), ``i_min < i_max``.
    feedback
        ``"tach_voltage"`` (speed loop on the tachogenerator voltage, the paper's Fig 9),
        ``"omega"`` (speed loop on rad/s) or ``"theta"`` (position loop on rad).
    tach_constant
        Tachogenerator constant in V s/rad, > 0: converts the speed reference to volts.
    """

    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.01
    derivative_time_constant: float = 1e-3
    derivative_on: str = "error"
    derivative_filter_start: str = "charged"
    u_min: float = -math.inf
    u_max: float = math.inf
    antiwindup: str = "back_calculation"
    tracking_time_constant: float | None = None
    i_min: float = -math.inf
    i_max: float = math.inf
    feedback: str = "tach_voltage"
    tach_constant: float = 1.0

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first parameter out of its range."""
        super().validate()
        for name in ("kp", "ki", "kd", "derivative_time_constant"):
            self._nonnegative(name)
        self._choice("derivative_on", DERIVATIVE_SOURCES)
        self._choice("derivative_filter_start", DERIVATIVE_FILTER_STARTS)
        if self.derivative_filter_start == "rest" and self.derivative_time_constant == 0.0:
            self._fail(
                "derivative_filter_start",
                "rest",
                "needs derivative_time_constant > 0 (an unfiltered kick is an impulse)",
            )
        self._ordered("u_min", "u_max")
        self._choice("antiwindup", ANTIWINDUP_MODES)
        if self.tracking_time_constant is not None:
            self._positive("tracking_time_constant")
        elif self.antiwindup == "back_calculation" and self.ki > 0.0 and self.kp == 0.0:
            self._fail(
                "tracking_time_constant",
                None,
                "must be given (> 0) for back_calculation when kp = 0 (Ti = kp/ki is 0)",
            )
        self._ordered("i_min", "i_max")
        self._choice("feedback", FEEDBACK_CHANNELS)
        self._positive("tach_constant")

    @property
    def effective_tracking_time_constant(self) -> float:
        """Back-calculation Tt in s: as given, else sqrt(Ti Td), Ti if kd = 0, inf if ki = 0
        (0 where Ti underflows: the law then takes the limit)."""
        if self.tracking_time_constant is not None:
            return float(self.tracking_time_constant)
        if self.ki == 0.0 or self.kp == 0.0:
            return math.inf
        ti = self.kp / self.ki
        td = self.kd / self.kp
        if td == 0.0:
            return ti
        # Ti Td underflows to 0 for a tiny kd, and a zero Tt divides by zero in the
        # back-calculation (found by tests/test_fuzz_laws): then sqrt(Ti) sqrt(Td).
        tt = math.sqrt(ti * td) or math.sqrt(ti) * math.sqrt(td)
        # A subnormal kp makes Ti 0 and Td inf (0 * inf: NaN): Ti Td is kd/ki, taken directly.
        return tt if math.isfinite(tt) else math.sqrt(self.kd / self.ki)


class Pid(ControlLaw[PidGains]):
    """Parallel PID ``u = kp e + ki int(e) + kd (filtered de/dt)``, clamped, with anti-windup.

    Signals: ``r`` and ``y`` (reference and feedback in the feedback channel's units),
    ``e = r - y``, ``e_dot`` (filtered derivative of ``e`` whatever ``derivative_on`` is, for
    Fig 11's phase plot), ``p``, ``i``, ``d`` (the three terms), ``u_unsat = p + i + d`` and
    ``u`` (clamped).
    """

    SIGNALS = ("r", "y", "e", "e_dot", "p", "i", "d", "u_unsat", "u")
    GAINS = PidGains

    def _reset_state(self) -> None:
        self._i = clamp(0.0, self._gains.i_min, self._gains.i_max)
        self._e_prev = NAN
        self._y_prev = NAN
        self._e_dot = 0.0  # filtered de/dt
        self._y_dot = 0.0  # filtered dy/dt
        self._excess = 0.0  # u - u_unsat of the last update, for back-calculation

    def _gains_changed(self, old: PidGains) -> None:
        self._i = clamp(self._i, self._gains.i_min, self._gains.i_max)

    @property
    def integral(self) -> float:
        """The integral term (command units) as it stands after the last update."""
        return self._i

    def _feedback(self, measurement: Measurement, reference: Reference) -> tuple[float, float]:
        g = self._gains
        if g.feedback == "tach_voltage":
            return g.tach_constant * reference.omega, measurement.tach_voltage
        if g.feedback == "omega":
            return reference.omega, measurement.omega
        return reference.theta, measurement.theta

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return self._feedback(measurement, reference)

    def _filter(self, state: float, delta: float, dt: float) -> float:
        """Advance the derivative filter by ``dt`` for an input change ``delta`` (exact for FOH)."""
        tau = self._gains.derivative_time_constant
        a = math.exp(-dt / tau) if tau > 0.0 else 0.0
        return a * state + (1.0 - a) * delta / dt

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        g = self._gains
        r, y = self._feedback(measurement, reference)
        e = r - y
        if dt > 0.0:
            self._e_dot = self._filter(self._e_dot, e - self._e_prev, dt)
            self._y_dot = self._filter(self._y_dot, y - self._y_prev, dt)
        elif math.isnan(self._e_prev) and g.derivative_filter_start == "rest":
            # The filter s/(T s + 1) from rest, its input stepping from 0 to its first value.
            tau = g.derivative_time_constant
            self._e_dot = e / tau
            self._y_dot = y / tau
        p = g.kp * e
        d = g.kd * (self._e_dot if g.derivative_on == "error" else -self._y_dot)
        i = self._i
        if dt > 0.0:
            candidate = i + g.ki * dt * e
            if g.antiwindup == "back_calculation":
                # Exact solution of i' = (u - u_unsat)/Tt over dt with the last update's excess;
                # Tt = 0 (Ti = kp/ki underflowed for a subnormal kp) is its limit, the whole
                # excess at once, as the batch law's exp(-dt/0) = 0 gives.
                tt = g.effective_tracking_time_constant
                decay = math.exp(-dt / tt) if tt > 0.0 else 0.0
                i = candidate + (1.0 - decay) * self._excess
            elif g.antiwindup == "conditional":
                u_try = p + candidate + d
                pushing_up = u_try > g.u_max and e > 0.0
                pushing_down = u_try < g.u_min and e < 0.0
                i = i if (pushing_up or pushing_down) else candidate
            else:
                i = candidate
            i = clamp(i, g.i_min, g.i_max)
        u_unsat = p + i + d
        u = clamp(u_unsat, g.u_min, g.u_max)
        self._i = i
        self._e_prev = e
        self._y_prev = y
        self._excess = u - u_unsat
        return u, (r, y, e, self._e_dot, p, i, d, u_unsat, u)


__all__ = [
    "ANTIWINDUP_MODES",
    "DERIVATIVE_FILTER_STARTS",
    "DERIVATIVE_SOURCES",
    "FEEDBACK_CHANNELS",
    "GainError",
    "Pid",
    "PidGains",
]
