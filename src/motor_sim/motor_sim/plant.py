"""The plant core: state equations, exact stepping, voltage saturation and named outputs.

This is what both the ROS node and the in-process loop drive, so both give the same numbers.
Time is kept as an integer step count; the stamp of step ``k`` is ``k * period_ns`` nanoseconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from motor_sim.errors import MotorSimError
from motor_sim.integrator import ExactStepper
from motor_sim.statespace import StateEquations

OUTPUT_QUANTITIES = ("theta", "omega", "current", "tach_voltage", "torque")
INITIAL_QUANTITIES = ("theta", "omega", "current")


class PlantError(MotorSimError, ValueError):
    """A plant setting is invalid; the message names the setting, its value and the range."""


def period_to_ns(period: float) -> int:
    """Period in integer nanoseconds; refuses periods that are not a whole number of ns."""
    if not (isinstance(period, int | float) and math.isfinite(period) and period > 0.0):
        raise PlantError(f"period: must be a finite number > 0 s, got {period!r}")
    ns = round(period * 1e9)
    if ns < 1 or abs(ns - period * 1e9) > 1e-6 * max(1.0, period * 1e9):
        raise PlantError(f"period: {period!r} s is not a whole number of nanoseconds")
    return ns


class PlantSample(NamedTuple):
    """Outputs at one step (SI): stamp in ns, angle rad, speed rad/s, current A, voltages V.

    Immutable; a named tuple because every step makes one (a frozen dataclass took 2 us)."""

    step: int
    stamp_ns: int
    theta: float
    omega: float
    current: float
    tach_voltage: float
    torque: float
    voltage: float

    @property
    def t(self) -> float:
        """Simulation time in seconds."""
        return self.stamp_ns * 1e-9


def initial_state(eqs: StateEquations, initial: Mapping[str, float]) -> np.ndarray:
    """The state vector whose outputs theta, omega (and current) take the ``initial`` values
    (unspecified ones zero): the unique solution of ``C x = y``, or :class:`PlantError`."""
    unknown = sorted(set(initial) - set(INITIAL_QUANTITIES))
    if unknown:
        raise PlantError(f"initial: unknown quantity '{unknown[0]}' (known: {INITIAL_QUANTITIES})")
    for q in initial:
        if q not in eqs.output_names:
            raise PlantError(f"initial.{q}: the model has no output '{q}'")
    names = [q for q in INITIAL_QUANTITIES if q in eqs.output_names]
    C = eqs.C[[eqs.output_index(q) for q in names]]
    y = np.array([float(initial.get(q, 0.0)) for q in names])
    if C.shape[0] != C.shape[1] and not y.any():
        # A model with more states (a whole closed loop): at rest, from its own initial state.
        x0 = eqs.initial_state
        return np.zeros(eqs.n_states) if x0 is None else np.array(x0, dtype=float)
    if C.shape[0] != C.shape[1]:
        raise PlantError(f"initial: {names} do not determine the model's states uniquely")
    try:
        return np.linalg.solve(C, y)
    except np.linalg.LinAlgError as err:
        raise PlantError(f"initial: {names} do not determine the model's states uniquely") from err


class Plant:
    """A plant stepped with a held terminal voltage and load torque per period.

    Parameters
    ----------
    eqs
        State equations with inputs ``voltage`` and ``load_torque`` and outputs among
        :data:`OUTPUT_QUANTITIES` (``theta`` and ``omega`` are required).
    period
        Step length in seconds.
    substeps
        Substeps per period for nonlinear elements (see :mod:`motor_sim.integrator`).
    voltage_max
        Terminal voltage limit in volts; commands are clamped to ``[-voltage_max, voltage_max]``.
        ``math.inf`` disables saturation.
    initial
        Initial values of ``theta`` (rad), ``omega`` (rad/s) and, where modelled, ``current`` (A).
    """

    def __init__(
        self,
        eqs: StateEquations,
        period: float,
        substeps: int = 10,
        voltage_max: float = math.inf,
        initial: dict[str, float] | None = None,
    ) -> None:
        for name in ("theta", "omega"):
            if name not in eqs.output_names:
                raise PlantError(
                    f"model: output '{name}' is required, outputs are {eqs.output_names}"
                )
        for name in (eqs.command_input, "load_torque"):
            if name not in eqs.input_names:
                raise PlantError(f"model: input '{name}' is required, inputs are {eqs.input_names}")
        if not voltage_max > 0.0:
            raise PlantError(f"voltage_max: must be > 0 V, got {voltage_max!r}")
        self.eqs = eqs
        self.period_ns = period_to_ns(period)
        self.period = self.period_ns * 1e-9
        self.voltage_max = float(voltage_max)
        self.stepper = ExactStepper(eqs, self.period, substeps)
        self._u = np.array([eqs.input_defaults.get(n, 0.0) for n in eqs.input_names], dtype=float)
        self._i_voltage = eqs.input_index(eqs.command_input)
        self._i_load = eqs.input_index("load_torque")
        self._rows = {q: eqs.output_index(q) for q in OUTPUT_QUANTITIES if q in eqs.output_names}
        self._sample_rows = tuple(
            self._rows.get(q, -1) for q in ("theta", "omega", "current", "tach_voltage", "torque")
        )
        self._linear_outputs = self.stepper.linear_outputs
        # Most models have no feedthrough: their outputs are C x alone, one product a step.
        self._feedthrough = bool(np.any(eqs.D))
        self.step_index = 0
        self.rejected_commands = 0
        self.clamped_commands = 0
        self._x = np.zeros(eqs.n_states)
        #: The outputs at the current state (with a NaN last, see :meth:`sample`), when the last
        #: step computed them in its own product; None: computed from the state when sampled.
        self._outputs: list[float] | None = None
        self.set_initial(initial or {})

    @property
    def x(self) -> np.ndarray:
        """The state vector (change it by assigning a new one: the next sample is then taken
        from it, not from the outputs the last step computed)."""
        return self._x

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._x = value
        self._outputs = None

    @property
    def stamp_ns(self) -> int:
        """Simulation time of the current step in nanoseconds."""
        return self.step_index * self.period_ns

    @property
    def has_current(self) -> bool:
        """Whether the model has an armature current (the inertia model has none)."""
        return "current" in self._rows

    def has_output(self, quantity: str) -> bool:
        """Whether the model provides ``quantity`` (one of :data:`OUTPUT_QUANTITIES`)."""
        return quantity in self._rows

    def set_initial(self, initial: dict[str, float]) -> None:
        """Set the state from physical initial values; unspecified quantities start at zero."""
        self.x = initial_state(self.eqs, initial)
        self.step_index = 0
        self.stepper.reset()

    def take_state_from(self, other: Plant) -> None:
        """Continue from another plant's physical state and step (after a parameter change)."""
        sample = other.sample()
        initial = {"theta": sample.theta, "omega": sample.omega}
        if self.has_current and other.has_current:
            initial["current"] = sample.current
        self.set_initial(initial)
        self.step_index = other.step_index
        self._u = other._u.copy()
        self._outputs = None  # computed with the inputs just taken over
        self.rejected_commands = other.rejected_commands
        self.clamped_commands = other.clamped_commands

    def safe_voltage(self, mode: str) -> float:
        """Terminal voltage of the drive's safe state for the coming step.

        ``brake`` shorts the terminals (0 V: the back-EMF current brakes the shaft). ``coast``
        opens the bridge: no current, no torque; the drive's terminals then float at the
        back-EMF, which is the voltage applied here (for models without a current, 0).
        """
        if mode == "brake" or not self.has_current:
            return 0.0
        x0 = self.x.copy()
        i_row = self.eqs.C[self._rows["current"]]
        # Remove the current from the state (i = 0), then take the voltage for which di/dt = 0.
        x0 = x0 - np.linalg.pinv(i_row[None, :]) @ np.array([i_row @ x0])
        u = self._u.copy()
        u[self._i_voltage] = 0.0
        drift = i_row @ (self.eqs.A @ x0 + self.eqs.B @ u)
        gain = i_row @ self.eqs.B[:, self._i_voltage]
        return float(-drift / gain)

    def saturate(self, voltage_command: float) -> float:
        """The terminal voltage the drive applies for a command: clamped, never non-finite.

        A non-finite command is rejected and the last applied voltage is held (and counted).
        """
        command = float(voltage_command)
        if not math.isfinite(command):
            self.rejected_commands += 1
            return float(self._u[self._i_voltage])
        applied = min(max(command, -self.voltage_max), self.voltage_max)
        if applied != command:
            self.clamped_commands += 1
        return applied

    def sample(self) -> PlantSample:
        """Outputs at the current step, with the inputs applied over the previous period."""
        values = self._outputs
        if values is None:
            if not self._linear_outputs:
                values = self.eqs.outputs(self._x, self._u).tolist()
            elif self._feedthrough:
                values = (self.eqs.C @ self._x + self.eqs.D @ self._u).tolist()
            else:
                values = (self.eqs.C @ self._x).tolist()
            values.append(math.nan)  # index -1: the quantities this model does not have
            self._outputs = values
        theta, omega, current, tach, torque = self._sample_rows
        k = self.step_index
        return PlantSample(
            k,
            k * self.period_ns,
            values[theta],
            values[omega],
            values[current],
            values[tach],
            values[torque],
            float(self._u[self._i_voltage]),
        )

    def step(self, voltage_command: float, load_torque: float = 0.0) -> float:
        """Advance one period with the saturated command held; returns the applied voltage."""
        applied = self.saturate(voltage_command)
        self._u[self._i_voltage] = applied
        self._u[self._i_load] = float(load_torque)
        self._x, outputs = self.stepper.step_outputs(self._x, self._u)
        if outputs is not None:
            outputs.append(math.nan)
        self._outputs = outputs
        self.step_index += 1
        return applied
