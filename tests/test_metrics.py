"""Metrics of synthetic runs whose answers are known analytically (servo_sim.analysis.metrics)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from servo_sim.analysis.metrics import METRIC_UNITS, compute_metrics, format_table

ZETA = 0.5
WN = 2.0  # rad/s
WD = WN * math.sqrt(1.0 - ZETA**2)
DT = 1e-3


def second_order(t: np.ndarray) -> np.ndarray:
    """Unit step response of wn² / (s² + 2 ζ wn s + wn²)."""
    phi = math.acos(ZETA)
    return 1.0 - np.exp(-ZETA * WN * t) / math.sqrt(1.0 - ZETA**2) * np.sin(WD * t + phi)


def exact_settling_time(threshold: float = 0.02) -> float:
    """Last time |y - 1| >= threshold: brute force on a 10 µs grid, refined by brentq."""
    t = np.arange(0.0, 20.0, 1e-5)
    outside = np.flatnonzero(np.abs(second_order(t) - 1.0) >= threshold)
    last = outside[-1]
    return brentq(
        lambda x: abs(second_order(np.array([x]))[0] - 1.0) - threshold, t[last], t[last + 1]
    )


def exact_crossing(level: float) -> float:
    """First time the response reaches ``level`` (monotonic before the peak at pi/wd)."""
    return brentq(lambda x: second_order(np.array([x]))[0] - level, 0.0, math.pi / WD)


def step_table(delay: float = 0.0, amplitude: float = 1.0, offset: float = 0.0) -> dict:
    """A position step of ``amplitude`` at t = delay from theta = offset, tracked second-order."""
    t = np.arange(0.0, 20.0 + delay, DT)
    tau = np.clip(t - delay, 0.0, None)
    theta = offset + amplitude * second_order(tau)
    reference = np.where(t >= delay, offset + amplitude, offset)
    return {"t": t, "theta": theta, "omega": np.gradient(theta, t), "theta_ref": reference}


def test_second_order_step_metrics_match_the_analytic_response() -> None:
    m = compute_metrics(step_table())
    assert m["quantity"] == "theta"
    mp = 100.0 * math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA**2))
    assert mp == pytest.approx(16.303, abs=1e-3)
    assert m["overshoot"] == pytest.approx(mp, abs=1e-3)  # peak sampled within 1 ms of pi/wd
    assert m["peak_time"] == pytest.approx(math.pi / WD, abs=DT)
    assert m["peak"] == pytest.approx(1.0 + mp / 100.0, abs=1e-5)
    assert m["settling_time"] == pytest.approx(exact_settling_time(), abs=DT)
    rise = exact_crossing(0.9) - exact_crossing(0.1)
    assert m["rise_time"] == pytest.approx(rise, abs=DT)
    assert m["steady_state_error"] == pytest.approx(0.0, abs=1e-8)


def test_step_metrics_shift_to_the_step_time_and_initial_value() -> None:
    """A step of -0.5 rad at t = 1 s from theta = 0.3 rad: same times, overshoot, shifted peak."""
    base = compute_metrics(step_table())
    m = compute_metrics(step_table(delay=1.0, amplitude=-0.5, offset=0.3))
    assert m["step_time"] == pytest.approx(1.0)
    for key in ("rise_time", "settling_time", "peak_time"):
        assert m[key] == pytest.approx(base[key], abs=1.5 * DT), key
    assert m["overshoot"] == pytest.approx(base["overshoot"], abs=1e-3)
    assert m["peak"] == pytest.approx(0.3 - 0.5 * (1.0 + base["overshoot"] / 100.0), abs=1e-5)


def test_a_loop_with_a_large_steady_state_error_is_reported_not_settled() -> None:
    table = step_table()
    table["theta"] = 0.5 * table["theta"]  # settles at half the reference
    m = compute_metrics(table)
    assert m["steady_state_error"] == pytest.approx(0.5, abs=1e-6)
    assert m["rise_time"] is None and m["settling_time"] is None
    assert "never reaches" in m["step_note"]
    classical = compute_metrics(table, settle_to="output")  # against its own final value
    assert classical["overshoot"] == pytest.approx(16.303, abs=1e-3)


def test_speed_loop_analyses_omega_and_open_loop_uses_the_final_value() -> None:
    t = np.arange(0.0, 20.0, DT)
    y = 3.0 * second_order(t)
    speed = {
        "t": t,
        "theta": np.cumsum(y) * DT,
        "omega": y,
        "omega_ref": np.full_like(t, 3.0),
        "theta_ref": np.full_like(t, np.nan),
    }
    m = compute_metrics(speed)
    assert (m["quantity"], m["output_unit"]) == ("omega", "rad/s")
    assert m["overshoot"] == pytest.approx(16.303, abs=1e-3)

    tau = np.clip(t - 0.01, 0.0, None)
    open_loop = {
        "t": t,
        "theta": np.zeros_like(t),
        "omega": 2.0 * (1.0 - np.exp(-tau / 0.5)),
        "voltage_command": np.where(t >= 0.01, 6.0, 0.0),
    }
    open_loop["voltage"] = open_loop["voltage_command"]
    m = compute_metrics(open_loop)
    assert m["quantity"] == "omega" and m["reference_final"] is None
    assert m["step_time"] == pytest.approx(0.01)
    assert m["overshoot"] == 0.0
    # First order: 10-90 % rise time = tau ln 9, against its own final value.
    assert m["rise_time"] == pytest.approx(0.5 * math.log(9.0), abs=DT)
    assert m["iae"] is None and m["steady_state_error"] is None


def test_a_sine_reference_gets_no_step_metrics_but_error_integrals() -> None:
    t = np.arange(0.0, 10.0, DT)
    table = {"t": t, "theta": np.sin(t) + 0.1, "omega": np.cos(t), "theta_ref": np.sin(t)}
    m = compute_metrics(table)
    assert m["rise_time"] is None and "not a step" in m["step_note"]
    assert m["iae"] == pytest.approx(0.1 * (t[-1] - t[0]))
    assert m["error_source"] == "reference - output" and m["error_unit"] == "rad"


@pytest.mark.parametrize("end", [1.0, 3.0, 7.0])
def test_error_integrals_of_a_decaying_exponential(end: float) -> None:
    t = np.linspace(0.0, end, 20001)
    e = np.exp(-t)
    table = {
        "t": t,
        "theta": np.zeros_like(t),
        "omega": np.zeros_like(t),
        "error": e,
        "theta_ref": np.zeros_like(t),
    }
    m = compute_metrics(table, {"controller": {"type": "smc"}})
    assert m["iae"] == pytest.approx(1.0 - math.exp(-end), rel=1e-7)  # trapezoid: O(h²)
    assert m["ise"] == pytest.approx((1.0 - math.exp(-2.0 * end)) / 2.0, rel=1e-7)
    assert m["itae"] == pytest.approx(1.0 - (1.0 + end) * math.exp(-end), rel=1e-7)
    assert (m["error_source"], m["error_unit"]) == ("error", "rad")


def test_error_integrals_skip_nan_rows_and_use_the_pid_feedback_unit() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    e = -np.ones_like(t)  # |e| = 1: IAE = duration of the finite part
    e[t < 0.5] = np.nan
    table = {"t": t, "theta": t, "omega": t, "error": e, "omega_ref": t}
    info = {"controller": {"type": "pid", "gains": {"feedback": "tach_voltage"}}}
    m = compute_metrics(table, info)
    assert m["iae"] == pytest.approx(1.5)
    assert m["error_unit"] == "V"


def test_chattering_of_a_square_wave_is_its_total_variation_per_second() -> None:
    n = np.arange(2001)  # samples 0 .. 2000, 1 ms apart: 0 .. 2 s
    t = n * DT
    frequency, amplitude = 5.0, 1.5  # Hz, V: half a period is 100 samples
    u = np.where((n // 100) % 2 == 0, amplitude, -amplitude)
    assert np.count_nonzero(np.diff(u)) == 20  # at 0.1, 0.2, ..., 2.0 s
    table = {"t": t, "theta": t, "omega": t, "voltage": u}
    m = compute_metrics(table)
    # Two jumps of 2 A per period: total variation per second 4 A f.
    assert m["chattering"] == pytest.approx(4.0 * amplitude * frequency, rel=1e-12)
    assert m["max_abs_voltage"] == amplitude
    table["voltage"] = np.where((n // 50) % 2 == 0, amplitude, -amplitude)  # twice as fast
    assert compute_metrics(table)["chattering"] == pytest.approx(8.0 * amplitude * frequency)


def test_time_in_saturation_of_a_synthetic_clamp() -> None:
    t = np.linspace(0.0, 2.0 * math.pi, 200001)
    command = 2.0 * np.sin(t)
    table = {
        "t": t,
        "theta": t,
        "omega": t,
        "voltage_command": command,
        "voltage": np.clip(command, -1.0, 1.0),
    }
    info = {"parameters": {"motor_sim": {"voltage_max": 1.0, "saturation_enabled": True}}}
    m = compute_metrics(table, info)
    # |2 sin t| > 1 on (pi/6, 5 pi/6) and (7 pi/6, 11 pi/6): 4 pi/3 s.
    assert m["saturation_time"] == pytest.approx(4.0 * math.pi / 3.0, abs=1e-4)
    assert m["voltage_max"] == 1.0 and m["max_abs_voltage"] == pytest.approx(1.0)
    # Without the limit in run_info the clamp is still seen through voltage != voltage_command.
    assert compute_metrics(table)["saturation_time"] == pytest.approx(4.0 * math.pi / 3.0, abs=1e-4)
    table["voltage"] = command.copy()  # nothing clamped: no saturation
    info["parameters"]["motor_sim"]["voltage_max"] = 3.0
    assert compute_metrics(table, info)["saturation_time"] == 0.0


def test_time_at_limit_counts_a_clamp_in_the_law_that_the_drive_never_sees() -> None:
    """The law clamps 2 sin t to its own u_max = -u_min = 1 V = the drive limit: the drive
    passes every command unchanged (saturation_time 0) yet u sits at the limit 4 pi/3 s."""
    t = np.linspace(0.0, 2.0 * math.pi, 200001)
    unsat = 2.0 * np.sin(t)
    command = np.clip(unsat, -1.0, 1.0)
    table = {"t": t, "theta": t, "omega": t, "voltage_command": command, "voltage": command}
    info = {
        "parameters": {"motor_sim": {"voltage_max": 1.0, "saturation_enabled": True}},
        "controller": {"type": "arsmc", "gains": {"u_min": -1.0, "u_max": 1.0}},
    }
    m = compute_metrics(table, info)
    expected = 4.0 * math.pi / 3.0
    assert m["saturation_time"] == 0.0
    assert m["time_at_law_limit"] == pytest.approx(expected, abs=1e-4)
    assert m["time_at_drive_limit"] == pytest.approx(expected, abs=1e-4)
    assert m["time_at_limit"] == pytest.approx(expected, abs=1e-4)
    # Without the limits in run_info, the recorded unsaturated command still shows the clamp.
    table["command_unsaturated"] = unsat
    m = compute_metrics(table, {})
    assert m["time_at_law_limit"] == pytest.approx(expected, abs=1e-4)
    assert m["time_at_drive_limit"] == 0.0  # no drive limit known
    # A law limit above the drive's: the drive clamps, the law never does.
    del table["command_unsaturated"]
    table["voltage_command"] = unsat
    table["voltage"] = command
    info["controller"]["gains"] = {"u_min": -5.0, "u_max": 5.0}
    m = compute_metrics(table, info)
    assert m["time_at_law_limit"] == 0.0
    assert m["time_at_limit"] == pytest.approx(expected, abs=1e-4) == m["saturation_time"]
    # Nothing clamped anywhere: zero.
    table["voltage"] = table["voltage_command"] = 0.4 * unsat
    assert compute_metrics(table, info)["time_at_limit"] == 0.0


def test_final_inertia_estimate_and_its_error() -> None:
    t = np.linspace(0.0, 5.0, 501)
    j_hat = 1.36 + 0.5 * np.exp(-t)
    j_hat[-3:] = np.nan  # trailing rows without a controller sample
    table = {"t": t, "theta": t, "omega": t, "inertia_estimate": j_hat}
    m = compute_metrics(table, {"controller": {"type": "arsmc", "true_inertia": 1.0}})
    final = 1.36 + 0.5 * math.exp(-t[-4])
    assert m["inertia_estimate_final"] == pytest.approx(final)
    assert m["inertia_true"] == 1.0
    assert m["inertia_error"] == pytest.approx(final - 1.0)
    assert m["inertia_error_relative"] == pytest.approx(final - 1.0)
    # The inertia model's J is the fallback; unknown J leaves the error None.
    assert compute_metrics(table, {"model_values": {"inertia": 2.0}})["inertia_true"] == 2.0
    assert compute_metrics(table)["inertia_error"] is None


def test_result_is_json_ready_with_documented_keys_and_format_table() -> None:
    m = compute_metrics(step_table())
    assert set(m) == set(METRIC_UNITS)
    assert all(v is None or isinstance(v, (float, str)) for v in m.values())
    json.dumps(m, allow_nan=False)
    other = compute_metrics(step_table(amplitude=2.0))
    text = format_table({"pid k_i=2": m, "pid k_i=5": other})
    lines = text.splitlines()
    assert lines[0].startswith("run") and "rise [s]" in lines[0] and "overshoot [%]" in lines[0]
    assert "max|u| [V]" not in lines[0]  # no run has a voltage column
    assert len(lines) == 4 and lines[2].startswith("pid k_i=2")
    assert f"{m['overshoot']:.4g}" in lines[2]
    assert len({len(line) for line in lines[:2]}) == 1  # header and rule aligned


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="quantity"):
        compute_metrics(step_table(), quantity="current")
    with pytest.raises(ValueError, match="settle_to"):
        compute_metrics(step_table(), settle_to="final")
    with pytest.raises(ValueError, match="'t'"):
        compute_metrics({"theta": np.zeros(3)})
