"""The load-step experiments in-process: the deviation the load causes against python-control's
continuous loop on the hand-written motor ODE (PID), the lost angle its integrator implies, the
ARSMC's boundary-layer offset, and the figure drawn from exactly those runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.image import imread

from motor_sim.ode import dc_motor_ode
from servo_sim.analysis.loaded_run import load_run
from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.in_process import run_in_process
from servo_sim.tools import reproduce_load_step as load_step

EXPERIMENTS = config_dir() / "experiments"
#: The ARSMC run shortened as in --quick: the step at 7.85 s and a little over 2 s after it.
ARSMC_DURATION = 10.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, list]:
    out = tmp_path_factory.mktemp("load_step")
    found = {}
    for name, (file, _) in load_step.SCENARIOS.items():
        extra = {"duration": ARSMC_DURATION} if name == "arsmc_motor_load_step" else {}
        exps = load_experiments(EXPERIMENTS / file, extra)
        found[name] = [
            load_run(run_in_process(e, out / name / e.variant, progress=False).out) for e in exps
        ]
    return found


def _volts(values) -> float:
    """R T_L/(eta n k) per N m of load: the voltage that holds it."""
    return values["armature_resistance"] / (
        values["gear_efficiency"] * values["gear_ratio"] * values["torque_constant"]
    )


def test_the_twin_without_load_is_the_same_run_until_the_step(runs) -> None:
    for name in load_step.SCENARIOS:
        free, loaded = load_step.pair(runs[name])
        step_time, amount = load_step.load_step(loaded.info)
        assert load_step.load_step(free.info) == (step_time, 0.0) and amount == 0.9
        before = loaded.table["t"] < step_time
        for column in ("theta", "omega", "current"):
            np.testing.assert_array_equal(free.table[column][before], loaded.table[column][before])


def test_pid_speed_dip_equals_the_continuous_loop_and_the_lost_angle_its_integrator(runs) -> None:
    import control

    free, loaded = load_step.pair(runs["pid_speed_load_step"])
    step_time, amount = load_step.load_step(loaded.info)
    values, gains = loaded.info["model_values"], loaded.info["controller"]["gains"]
    motor = dc_motor_ode(values)  # the hand-written ODE, not the bond graph the run stepped
    c_omega = motor.C[[motor.output_index("omega")], :]
    p_v = control.tf(control.ss(motor.A, motor.B[:, [0]], c_omega, 0))
    p_d = control.tf(control.ss(motor.A, motor.B[:, [1]], c_omega, 0))
    kp, ki, kd = gains["kp"], gains["ki"], gains["kd"]
    tf_ = gains["derivative_time_constant"]
    pid = control.tf([kp * tf_ + kd, kp + ki * tf_, ki], [tf_, 1.0, 0.0])
    loop = p_d * control.feedback(1, values["tach_constant"] * pid * p_v)
    t = loaded.table["t"]
    after = t >= step_time
    _, expected = control.step_response(amount * loop, t[after] - step_time)
    deviation = loaded.table["omega"] - free.table["omega"]
    peak = np.max(np.abs(expected))
    assert np.max(np.abs(deviation[after] - expected)) < 0.01 * peak  # 10 kHz vs continuous
    rows = {r["deviation"]: r for r in load_step.rows("pid_speed_load_step", runs[
        "pid_speed_load_step"])}  # fmt: skip
    speed, angle = rows["ω - ω_unloaded [rad/s]"], rows["θ - θ_unloaded [rad]"]
    assert speed["peak"] == pytest.approx(peak, rel=0.01)
    assert speed["peak"] > load_step.SPEED_BAND and 0.0 < speed["recovered after [s]"] < 0.3
    # what is left at the end is the continuous loop's slow tail, a thousandth of the dip
    window = t[after] >= t[-1] - load_step.WINDOW["pid_speed_load_step"]
    final = speed["final (mean, last window)"]
    assert final == pytest.approx(np.mean(expected[window]), abs=0.01 * abs(final))
    assert abs(final) < 1e-3 * peak
    # the integrator supplies R T_L/(eta n k): int e dt = that / k_i, e = k_tach (w_d - w)
    lost = -amount * _volts(values) / (ki * values["tach_constant"])
    assert angle["final (mean, last window)"] == pytest.approx(lost, rel=1e-3)
    assert angle["predicted final"] == pytest.approx(lost, rel=1e-12)


def test_arsmc_keeps_the_boundary_layer_offset(runs) -> None:
    _, loaded = load_step.pair(runs["arsmc_motor_load_step"])
    step_time, amount = load_step.load_step(loaded.info)
    values, gains = loaded.info["model_values"], loaded.info["controller"]["gains"]
    g = gains["k_s"] + gains["k"] / gains["boundary_width"]
    offset = -amount * _volts(values) / (gains["c"] * g)
    rows = {r["deviation"]: r for r in load_step.rows("arsmc_motor_load_step", runs[
        "arsmc_motor_load_step"])}  # fmt: skip
    angle, speed = rows["θ - θ_unloaded [rad]"], rows["ω - ω_unloaded [rad/s]"]
    assert angle["final (mean, last window)"] == pytest.approx(offset, rel=0.02)
    assert angle["recovered after [s]"] is None  # no integral action: the offset stays
    assert speed["recovered after [s]"] is not None and speed["recovered after [s]"] < 0.5
    # the sliding variable stays inside the boundary layer, where that offset holds
    after = loaded.table["t"] >= step_time + 0.5
    assert np.max(np.abs(loaded.table["sliding_surface"][after])) < gains["boundary_width"]
    assert math.isfinite(speed["peak"]) and speed["peak"] > 0.0


def test_the_figure_draws_the_runs_and_the_deviation(runs, tmp_path) -> None:
    path = tmp_path / load_step.FIGURE
    result = load_step.plot(runs, path)
    assert (imread(path)[..., :3] < 0.9).mean() > 0.01
    for name in load_step.SCENARIOS:
        free, loaded = load_step.pair(runs[name])
        line = result.axes_data[f"{name}/deviation"]["deviation"]
        column = "omega" if name == "pid_speed_load_step" else "theta"
        np.testing.assert_array_equal(line.y, loaded.table[column] - free.table[column])
        limits = [y for y, _ in result.hlines[f"{name}/torque"]]
        assert sorted(limits) == [-1.8, 1.8]
        assert [t for t, _ in result.vlines[f"{name}/response"]] == [
            load_step.load_step(loaded.info)[0]
        ]
    text = "\n".join(load_step.report_section(runs))
    assert f"({load_step.FIGURE})" in text and "predicted final" in text
