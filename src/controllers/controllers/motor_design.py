"""The geared DC motor in the form ``J theta'' = u + d`` with u a voltage (paper section 4.4).

With the inductance neglected (``L di/dt = 0``): ``V = R i + k n omega`` and, at the output shaft,
``eta n k i = J_eq omega' + B_eq omega`` (``J_eq = eta n^2 J_m + J_L``,
``B_eq = eta n^2 B_m + B_L``: the gear passes eta times the torque the rotor delivers, after its
own inertia and friction, as in the bond graph; back-EMF constant equal to the torque
constant). Eliminating i:
``V = (R J_eq/(eta n k)) omega' + (R B_eq/(eta n k) + k n) omega``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from controllers.errors import ControllersError

PARAMETER_NAMES = (
    "armature_resistance",
    "torque_constant",
    "rotor_inertia",
    "rotor_viscous_friction",
    "gear_ratio",
    "gear_efficiency",
    "load_inertia",
    "load_viscous_friction",
)
#: Terms a model may leave out (0): the paper's eqs (1)-(2) as printed put J and B on the output
#: side of the gear (config/models/dc_motor_paper_literal.yaml), so that model has no rotor terms.
OPTIONAL_NAMES = frozenset({"rotor_inertia", "rotor_viscous_friction"})


class MotorParameterError(ControllersError, ValueError):
    """A motor parameter is missing or out of range; the message names it."""


@dataclass(frozen=True)
class VoltageReferredModel:
    """``inertia theta'' = V - damping theta' + d`` at the output shaft, u = V.

    Attributes
    ----------
    inertia
        J_v = R J_eq/(eta n k) in V s^2/rad: the J of eqs 3-19 when u is the armature voltage.
    damping
        b_v = R B_eq/(eta n k) + k n in V s/rad: back-EMF plus viscous friction, referred to volts.
    """

    inertia: float
    damping: float

    @property
    def time_constant(self) -> float:
        """Mechanical time constant J_v / b_v in s."""
        return self.inertia / self.damping

    @property
    def speed_gain(self) -> float:
        """Steady-state output speed per volt, 1 / b_v in rad/(V s)."""
        return 1.0 / self.damping


def _get(params: Mapping[str, float], name: str, *, positive: bool) -> float:
    if name not in params and name in OPTIONAL_NAMES:
        return 0.0
    if name not in params:
        raise MotorParameterError(f"{name}: missing (needed: {list(PARAMETER_NAMES)})")
    value = params[name]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MotorParameterError(f"{name} = {value!r}: must be a finite number")
    if (value <= 0.0) if positive else (value < 0.0):
        raise MotorParameterError(f"{name} = {value!r}: must be {'>' if positive else '>='} 0")
    return float(value)


def voltage_referred_model(params: Mapping[str, float]) -> VoltageReferredModel:
    """J_v and b_v of the geared motor from the ``dc_motor`` parameters (SI units).

    ``gear_ratio`` n is motor speed over output speed (81 for the paper's gear), ``gear_efficiency``
    eta in (0, 1]; ``load_inertia`` and the two viscous frictions may be 0, and the rotor terms
    may be absent (:data:`OPTIONAL_NAMES`).
    """
    r = _get(params, "armature_resistance", positive=True)
    k = _get(params, "torque_constant", positive=True)
    j_m = _get(params, "rotor_inertia", positive=False)
    b_m = _get(params, "rotor_viscous_friction", positive=False)
    n = _get(params, "gear_ratio", positive=True)
    eta = _get(params, "gear_efficiency", positive=True)
    if eta > 1.0:
        raise MotorParameterError(f"gear_efficiency = {eta!r}: must be in (0, 1]")
    j_l = _get(params, "load_inertia", positive=False)
    b_l = _get(params, "load_viscous_friction", positive=False)
    j_eq = eta * n * n * j_m + j_l
    b_eq = eta * n * n * b_m + b_l
    if j_eq <= 0.0:
        raise MotorParameterError("rotor_inertia, load_inertia: the reflected inertia must be > 0")
    scale = r / (eta * n * k)
    return VoltageReferredModel(inertia=scale * j_eq, damping=scale * b_eq + k * n)


__all__ = [
    "OPTIONAL_NAMES",
    "PARAMETER_NAMES",
    "MotorParameterError",
    "VoltageReferredModel",
    "voltage_referred_model",
]
