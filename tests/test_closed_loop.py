"""The paper's closed loops, in process, from the shipped experiment files (full durations):
the PID k_i sweep (Figs 10/11), the SMC (Fig 13), the ARSMC on the general model (Figs 14/15)
and on the real motor with 12 V saturation (Figs 17/18)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from control import step_info

from servo_sim.experiment import load_experiment, load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.loop import Trace, simulate

EXPERIMENTS = config_dir() / "experiments"


def times(trace: Trace) -> np.ndarray:
    return trace.stamp_ns * 1e-9


def test_pid_ki_sweep_overshoot_rises_and_error_vanishes() -> None:
    runs = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep.yaml")
    ki = [exp.controllers[0].gains["ki"] for exp in runs]
    assert ki == sorted(ki) and len(ki) == 4
    overshoot = []
    for exp in runs:
        trace = simulate(exp)
        t, omega = times(trace), trace.plant["omega"]
        reference = trace.reference["omega"]
        assert np.all(reference == 1.0)  # the 1 rad/s step at t = 0
        overshoot.append(step_info(omega, T=t, yfinal=1.0)["Overshoot"])
        # integral action: no steady-state speed error at the end of the 0.3 s run
        assert abs(omega[-1] - 1.0) < 1e-3, exp.variant
    # more integral gain, more overshoot (the paper's Fig 10): 0 %, ~2.7 %, ~13 %, ~25 %
    assert all(a < b for a, b in itertools.pairwise(overshoot)), overshoot
    assert overshoot[-1] > 10.0


def test_smc_reaches_the_surface_and_stays_in_a_band() -> None:
    exp = load_experiment(EXPERIMENTS / "smc_general.yaml")
    trace = simulate(exp)
    t = times(trace)
    s = trace.signals["smc_controller"]["s"]
    assert abs(s[0]) > 0.1  # starts off the surface (theta(0) = 0.3, omega(0) = 1)

    reached = np.flatnonzero(np.abs(s) < 0.05)
    assert reached.size, "s never reached |s| < 0.05"
    k = reached[0]
    assert t[k] < 0.5
    assert np.max(np.abs(s[k:])) < 0.05  # once near, it never leaves

    # After s first changes sign the law switches every step: s_dot = -k sign(s) - F/J
    # (eq 9 cancels J theta_d'' exactly, not the friction F = 0.5 omega + 1.5 sign(omega)), so
    # one 1 ms step moves s by at most (k + max|F|/J) T = (0.5 + ~0.2) * 1e-3 ~ 7e-4. The
    # simulation gives max |s| = 7.0e-4 afterwards: the band is one step of the reaching law.
    crossed = np.flatnonzero(np.sign(s) != np.sign(s[0]))[0]
    assert t[crossed] < 0.5
    omega = trace.plant["omega"]
    J, k_gain, T = 10.0, 0.5, 1e-3
    friction_max = 0.5 * np.max(np.abs(omega)) + 1.5
    band = (k_gain + friction_max / J) * T
    assert np.max(np.abs(s[crossed:])) <= band * 1.01
    assert band < 1e-3


def test_arsmc_general_estimate_stays_in_bounds_and_tracks() -> None:
    exp = load_experiment(EXPERIMENTS / "arsmc_general.yaml")
    trace = simulate(exp)
    t = times(trace)
    J_hat = trace.signals["arsmc_controller"]["J_hat"]
    # the projection law keeps J_hat in [inertia_min, inertia_max] at every step
    assert np.all((J_hat >= 0.5) & (J_hat <= 1.5))
    assert np.ptp(J_hat) > 0.1  # it did adapt
    error = np.abs(trace.plant["theta"] - np.sin(t))
    assert np.max(error[t >= 2.0]) < 1e-3  # measured 2.3e-4


def test_arsmc_on_the_real_motor_as_the_paper_describes_it_stays_far_from_the_limit() -> None:
    """Figs 17/18 at 10 kHz with sat(s/phi): smooth u, max |u| 1.4 V of 12, speed error
    0.0025 rad/s rms after 2 s (measured). Tracking sin t, u is the voltage the motor needs:
    J_v theta_d'' + b_v theta_d' of the voltage-referred model (an independent law)."""
    from controllers.motor_design import voltage_referred_model

    exp = load_experiment(EXPERIMENTS / "arsmc_motor.yaml")
    trace = simulate(exp)
    t = times(trace)
    u = trace.plant["voltage"]
    late = t >= 2.0
    assert np.max(np.abs(u)) < 3.0
    model = voltage_referred_model(exp.plant_settings.model_values)
    needed = -model.inertia * np.sin(t) + model.damping * np.cos(t)
    assert np.sqrt(np.mean(u[late] ** 2)) == pytest.approx(
        np.sqrt(np.mean(needed[late] ** 2)), rel=0.05
    )
    speed_error = trace.plant["omega"] - trace.reference["omega"]
    assert np.sqrt(np.mean(speed_error[late] ** 2)) < 0.01
    assert np.max(np.abs(trace.plant["theta"] - np.sin(t))[late]) < 0.01


def test_arsmc_on_the_real_motor_at_1khz_respects_the_drive_limit() -> None:
    exp = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    trace = simulate(exp)
    t = times(trace)
    voltage = trace.plant["voltage"]
    assert np.all(np.abs(voltage) <= 12.0)  # the drive's saturation, at every step
    assert np.max(np.abs(voltage)) == pytest.approx(12.0)  # and the law does run into it
    J_hat = trace.signals["arsmc_controller"]["J_hat"]
    J_v = exp.controllers[0].true_inertia
    assert np.all((J_hat >= 0.5 * J_v * (1 - 1e-12)) & (J_hat <= 1.5 * J_v * (1 + 1e-12)))
    # Tracking of sin t after the initial transient (theta(0) = 0.2). The paper's Figs 17/18
    # show this loop following sin t with the voltage held at the 12 V limit. Measured here:
    # after 2 s the command sits at +-12 V at every step (the switching gain k = 15.01 V alone
    # exceeds the limit, so u is bang-bang), and |theta - sin t| stays below 0.029 rad (max,
    # near t = 7.85 s) with a mean of 0.0145 rad. Bounds: 0.05 rad max and 0.02 rad mean.
    error = np.abs(trace.plant["theta"] - np.sin(t))
    assert np.max(error[t >= 2.0]) < 0.05
    assert np.mean(error[t >= 2.0]) < 0.02
