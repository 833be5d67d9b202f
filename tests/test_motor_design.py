"""Voltage-referred motor model (section 4.4) against Table 1 and the full 2nd-order motor ODE."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.motor_design import MotorParameterError, voltage_referred_model

# Maxon A-max 26 (110961) with the 81:1 gear (paper Tables 1 and 2), SI units.
TABLE_1 = {
    "armature_resistance": 3.13,
    "torque_constant": 16.8e-3,
    "rotor_inertia": 13.2e-7,  # 13.2 g cm^2
    "rotor_viscous_friction": 0.0,
    "gear_ratio": 81.0,
    "gear_efficiency": 1.0,
    "load_inertia": 0.0,
    "load_viscous_friction": 0.0,
}


def test_table1_voltage_referred_inertia() -> None:
    model = voltage_referred_model(TABLE_1)
    assert model.inertia == pytest.approx(3.13 * 81**2 * 1.32e-6 / (81 * 0.0168), rel=1e-12)
    assert model.inertia == pytest.approx(0.0199, abs=5e-5)
    assert model.damping == pytest.approx(81 * 0.0168)
    # Without friction J_v/b_v is the motor's mechanical time constant R J_m / k^2 (14.7 ms).
    assert model.time_constant == pytest.approx(3.13 * 13.2e-7 / 0.0168**2, rel=1e-12)
    assert model.time_constant == pytest.approx(14.7e-3, rel=0.01)


def test_gear_efficiency_scales_only_the_load_inertia() -> None:
    # The rotor's inertia torque acts before the lossy gear, so with no load eta cancels out;
    # a load inertia is divided by eta.
    lossy = voltage_referred_model({**TABLE_1, "gear_efficiency": 0.8})
    assert lossy.inertia == pytest.approx(0.0199, rel=2e-3)
    loaded = voltage_referred_model({**TABLE_1, "gear_efficiency": 0.8, "load_inertia": 1e-3})
    assert loaded.inertia == pytest.approx(0.0199 + 3.13 * 1e-3 / (0.8 * 81 * 0.0168), rel=2e-3)


def _full_motor_speed(params: dict, inductance: float, volts: float, t: np.ndarray) -> np.ndarray:
    """Output speed of ``L i' = V - R i - k n w``, ``J_eq w' = eta n k i - B_eq w`` from rest."""
    r, k, n, eta = (
        params[x]
        for x in ("armature_resistance", "torque_constant", "gear_ratio", "gear_efficiency")
    )
    j_eq = eta * n**2 * params["rotor_inertia"] + params["load_inertia"]
    b_eq = eta * n**2 * params["rotor_viscous_friction"] + params["load_viscous_friction"]

    def f(_t: float, x: np.ndarray) -> list[float]:
        i, w = x
        return [(volts - r * i - k * n * w) / inductance, (eta * n * k * i - b_eq * w) / j_eq]

    soln = solve_ivp(f, (0.0, t[-1]), [0.0, 0.0], method="Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    assert soln.success, soln.message
    return soln.y[1]


def test_first_order_model_matches_full_motor_as_inductance_vanishes() -> None:
    params = {
        **TABLE_1,
        "gear_efficiency": 0.8,
        "rotor_viscous_friction": 2e-6,
        "load_inertia": 4e-3,
        "load_viscous_friction": 5e-3,
    }
    model = voltage_referred_model(params)
    volts = 12.0
    t = np.linspace(0.0, 5.0 * model.time_constant, 400)
    reduced = volts / model.damping * (1.0 - np.exp(-t / model.time_constant))
    scale = volts / model.damping
    errors = {}
    for inductance in (0.333e-3, 1e-6):
        full = _full_motor_speed(params, inductance, volts, t)
        errors[inductance] = np.abs(full - reduced).max() / scale
    assert errors[1e-6] < 1e-3
    assert errors[0.333e-3] > 10 * errors[1e-6]  # the gap is the neglected L/R, not a fluke


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("armature_resistance", 0.0, "> 0"),
        ("torque_constant", -1.0, "> 0"),
        ("gear_efficiency", 1.2, "(0, 1]"),
        ("load_inertia", -1e-3, ">= 0"),
        ("rotor_inertia", math.nan, "finite"),
    ],
)
def test_invalid_parameters_are_named(name: str, value: float, fragment: str) -> None:
    with pytest.raises(MotorParameterError) as info:
        voltage_referred_model({**TABLE_1, name: value})
    assert name in str(info.value) and fragment in str(info.value)


def test_missing_parameter_is_named() -> None:
    params = dict(TABLE_1)
    del params["gear_ratio"]
    with pytest.raises(MotorParameterError, match="gear_ratio"):
        voltage_referred_model(params)
