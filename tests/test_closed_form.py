"""Closed-form anchors: sampled closed loops of the shipped classes converge to the exact
continuous solutions with an error proportional to the period T (first order, the zero-order
hold's), checked by the slope of log(error) against log(T).

* Simple SMC, the book's chap2_1 setting (J theta'' = u, J = 10, c = k = 0.5, theta(0) = 0.5,
  theta'(0) = 1, theta_d = sin t, no disturbance): s' = -k sign(s) exactly, so
  s(t) = s0 - k t until t_r = s0/k = 0.5 s and 0 after; e' = -c e + s gives
  e(t) = 2.5 - t - 2 exp(-t/2) before t_r and e(t_r) exp(-c (t - t_r)) after.
* PID speed loop on the motor without saturation: the linear closed loop of the continuous PID
  (filtered derivative) and the 2-state motor, solved exactly by a matrix exponential, with the
  derivative filter started at rest or charged.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.loop import simulate

EXPERIMENTS = config_dir() / "experiments"
PERIODS = (2e-3, 1e-3, 5e-4, 2.5e-4)
#: The PID's periods start at its 1 ms derivative filter: a kick held for T >> 1 ms is no
#: approximation of the filter's exp(-t/T_f) at all.
PID_PERIODS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)


def slope(periods, errors) -> float:
    """Order of convergence: the least-squares slope of log(error) against log(T)."""
    return float(np.polyfit(np.log(periods), np.log(errors), 1)[0])


def smc_exact(t: np.ndarray) -> np.ndarray:
    c, k, e0, s0 = 0.5, 0.5, 0.5, 0.25
    t_r = s0 / k
    a = s0 / c + k / c**2
    before = a - (k / c) * t + (e0 - a) * np.exp(-c * t)
    e_r = a - (k / c) * t_r + (e0 - a) * math.exp(-c * t_r)
    return np.where(t <= t_r, before, e_r * np.exp(-c * (t - t_r)))


def test_simple_smc_converges_to_the_closed_form_error_with_order_one() -> None:
    errors = []
    for period in PERIODS:
        exp = load_experiments(
            EXPERIMENTS / "smc_general.yaml",
            {
                "duration": 5.0,
                "plant.period": period,
                "plant.initial_position": 0.5,
                "plant.initial_velocity": 1.0,
                "plant.model.viscous_friction": 0.0,
                "plant.model.coulomb_friction": 0.0,
            },
        )[0]
        trace = simulate(exp)
        t = trace.stamp_ns * 1e-9
        e = trace.signals["smc_controller"]["e"]
        errors.append(float(np.max(np.abs(e - smc_exact(t)))))
    assert errors[-1] < 1e-3
    assert 0.8 < slope(PERIODS, errors) < 1.2, errors


def motor_matrices(values: dict) -> tuple[np.ndarray, np.ndarray]:
    """x = (i, omega): L i' = V - R i - k n omega, J_eq omega' = eta n k i - B_eq omega."""
    r, ell = values["armature_resistance"], values["armature_inductance"]
    k = values["torque_constant"]
    n, eta = values["gear_ratio"], values["gear_efficiency"]
    j_eq = eta * n * n * values["rotor_inertia"] + values["load_inertia"]
    b_eq = eta * n * n * values["rotor_viscous_friction"] + values["load_viscous_friction"]
    a = np.array([[-r / ell, -k * n / ell], [eta * n * k / j_eq, -b_eq / j_eq]])
    return a, np.array([1.0 / ell, 0.0])


def pid_exact(values: dict, gains: dict, start: str, t: np.ndarray) -> np.ndarray:
    """omega(t) of the continuous loop u = kp e + ki int e + kd s/(T s + 1) e, e = 1 - k_t omega,
    from rest; the filter state x_f (T x_f' = e - x_f, d = kd (e - x_f)/T) starts at 0 (rest)
    or at e(0) = 1 (charged)."""
    a_p, b_p = motor_matrices(values)
    kp, ki, kd, tau = gains["kp"], gains["ki"], gains["kd"], gains["derivative_time_constant"]
    kt = values["tach_constant"]
    # z = (i, omega, integral of e, x_f, r); r' = 0. e = r - kt omega.
    e_row = np.array([0.0, -kt, 0.0, 0.0, 1.0])
    u_row = (kp + kd / tau) * e_row + np.array([0.0, 0.0, ki, -kd / tau, 0.0])
    m = np.zeros((5, 5))
    m[:2, :2] = a_p
    m[:2, :] += np.outer(b_p, u_row)
    m[2] = e_row
    m[3] = (e_row - np.array([0.0, 0.0, 0.0, 1.0, 0.0])) / tau
    z0 = np.array([0.0, 0.0, 0.0, 1.0 if start == "charged" else 0.0, 1.0])
    step = expm(m * (t[1] - t[0]))
    out = np.empty_like(t)
    z = z0
    for index in range(len(t)):
        out[index] = z[1]
        z = step @ z
    return out


def pid_runs(start: str, period: float):
    exps = load_experiments(
        EXPERIMENTS / "pid_speed_ki_sweep.yaml",
        {
            "plant.period": period,
            "plant.saturation_enabled": False,
            "controllers.0.gains.derivative_filter_start": start,
        },
    )
    return exps


@pytest.mark.parametrize("start", ["charged", "rest"])
def test_pid_speed_loop_converges_to_the_continuous_step_response_with_order_one(start) -> None:
    errors = []
    for period in PID_PERIODS:
        worst = 0.0
        for exp in pid_runs(start, period):
            trace = simulate(exp)
            t = trace.stamp_ns * 1e-9
            exact = pid_exact(exp.plant_settings.model_values, exp.controllers[0].gains, start, t)
            worst = max(worst, float(np.max(np.abs(trace.plant["omega"] - exact))))
        errors.append(worst)
    assert errors[-1] < 0.025  # rad/s, on a 1 rad/s step (measured 0.005 charged, 0.020 rest)
    assert 0.8 < slope(PID_PERIODS, errors) < 1.2, errors


def test_charged_and_rest_loops_differ_however_small_the_period() -> None:
    """The derivative kick kd e(0)/T of the filter at rest is a property of the continuous loop,
    not of the sampling: the two closed loops stay apart as T shrinks."""
    gaps = []
    for period in (1e-3, 2.5e-4, 6.25e-5):
        rest = simulate(pid_runs("rest", period)[0]).plant["omega"]
        charged = simulate(pid_runs("charged", period)[0]).plant["omega"]
        gaps.append(float(np.max(np.abs(rest - charged))))
    values = pid_runs("rest", 1e-4)[0]
    t = np.arange(0.0, 0.3, 1e-4)
    gains = values.controllers[0].gains
    model = values.plant_settings.model_values
    rest, charged = (pid_exact(model, gains, start, t) for start in ("rest", "charged"))
    exact_gap = np.max(np.abs(rest - charged))
    assert exact_gap > 0.2  # rad/s
    assert min(gaps) > 0.2
    assert gaps[-1] == pytest.approx(exact_gap, rel=0.1)
