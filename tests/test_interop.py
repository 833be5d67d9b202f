"""python-control interop: the exported plant is the plant, runs convert, LTI controllers run."""

from __future__ import annotations

import control
import numpy as np
import pytest

from motor_sim.plant_settings import build_plant
from servo_sim import paths
from servo_sim.experiment import load_experiment, load_experiments
from servo_sim.interop import lti_gains, nonlinear_system, state_space, time_response
from servo_sim.sim.batch import variant
from servo_sim.sim.in_process import run_in_process
from servo_sim.sim.loop import simulate

EXPERIMENTS = paths.config_dir() / "experiments"
STEP = EXPERIMENTS / "open_loop_step.yaml"
LTI = EXPERIMENTS / "lti_position.yaml"


def _table1_poles(values) -> np.ndarray:
    """0 and the roots of (L s + R)(J s + B) + k^2 at the rotor (J, B reflected from the load)."""
    n = values["gear_ratio"]
    J = values["rotor_inertia"] + values["load_inertia"] / n**2
    B = values["rotor_viscous_friction"] + values["load_viscous_friction"] / n**2
    R, L, k = (
        values["armature_resistance"],
        values["armature_inductance"],
        values["torque_constant"],
    )
    return np.sort(np.append(np.roots([L * J, R * J + L * B, R * B + k**2]).real, 0.0))


def test_state_space_is_named_and_has_table1_poles():
    exp = load_experiment(STEP)
    sys = state_space(exp)
    assert sys.input_labels == ["voltage", "load_torque", "tach_current"]
    assert sys.output_labels[:2] == ["theta", "omega"] and "current" in sys.output_labels
    assert sys.state_labels == ["p_L_a", "p_J_m", "theta"]
    poles = np.sort(sys.poles().real)
    np.testing.assert_allclose(
        poles, _table1_poles(exp.plant_settings.model_values), rtol=1e-9, atol=1e-9
    )
    np.testing.assert_allclose(poles, [-9330.57, -70.4439, 0.0], rtol=0, atol=0.01)


def test_step_response_equals_the_plants():
    exp = variant(load_experiment(STEP), plant={"saturation_enabled": False})
    plant = build_plant(exp.plant_settings)
    steps, volts = 300, 6.0
    rows = {q: [] for q in ("theta", "omega", "current")}
    for _ in range(steps + 1):
        s = plant.sample()
        for q, values in rows.items():
            values.append(getattr(s, q))
        plant.step(volts, 0.0)
    T = np.arange(steps + 1) * plant.period
    sys = state_space(exp)
    U = np.zeros((sys.ninputs, T.size))
    U[sys.find_input("voltage")] = volts
    response = control.forced_response(sys, T, U)
    for q, values in rows.items():
        got = response.outputs[sys.find_output(q)]
        np.testing.assert_allclose(
            got, values, rtol=0, atol=1e-9 * np.max(np.abs(values)), err_msg=q
        )


def test_nonlinear_system_smoothed_friction_follows_the_exact_plant():
    exp = variant(
        load_experiment(STEP),
        model={"load_coulomb_friction": 0.05},
        plant={"saturation_enabled": False},
    )
    plant = build_plant(exp.plant_settings)
    steps, volts = 200, 6.0
    omega = []
    for _ in range(steps + 1):
        omega.append(plant.sample().omega)
        plant.step(volts, 0.0)
    T = np.arange(steps + 1) * plant.period
    sys = nonlinear_system(exp, smoothing=1e-3)
    U = np.zeros((sys.ninputs, T.size))
    U[sys.find_input("voltage")] = volts
    out = control.input_output_response(sys, T, U, solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    got = out.outputs[sys.find_output("omega")]
    friction_free = state_space(variant(exp, model={"load_coulomb_friction": 0.0}))
    free = control.forced_response(friction_free, T, U).outputs[sys.find_output("omega")]
    assert np.max(np.abs(free - omega)) > 0.01 * np.max(np.abs(omega))  # friction matters here
    np.testing.assert_allclose(got, omega, rtol=0, atol=2e-3 * np.max(np.abs(omega)))


def test_run_as_time_response(tmp_path):
    exp = load_experiments(STEP, {"duration": 0.05})[0]
    result = run_in_process(exp, tmp_path / "run", progress=False)
    response = time_response(result.out, outputs=("theta", "omega", "current"))
    trace = simulate(exp)
    assert response.output_labels == ["theta", "omega", "current"]
    np.testing.assert_array_equal(response.time, trace.stamp_ns / 1e9)
    np.testing.assert_array_equal(response.outputs[1], trace.plant["omega"])
    with pytest.raises(ValueError, match="no column 'nope'"):
        time_response(result.out, outputs=("nope",))


def test_lti_controller_is_the_discretised_system():
    """The recorded command is python-control's discrete C(z) driven by the recorded error."""
    kp, ki, kd, tau = 20.0, 10.0, 0.5, 0.005
    C = control.tf([kd + kp * tau, kp + ki * tau, ki], [tau, 1.0, 0.0])
    gains = lti_gains(C, 1e-3)
    overrides = {f"controllers.0.gains.{k}": v for k, v in gains.items()}
    exp = load_experiments(LTI, {**overrides, "duration": 0.3, "plant.saturation_enabled": False})[
        0
    ]
    trace = simulate(exp)
    node = "lti_controller"
    e = trace.signals[node]["e"]
    T = trace.stamp_ns / 1e9
    predicted = control.forced_response(control.c2d(C, 1e-3, "tustin"), T, e).outputs
    np.testing.assert_allclose(trace.commands[node], predicted, rtol=1e-9, atol=1e-9)
    # The closed loop equals python-control's sampled loop: ZOH plant, C(z), unity feedback.
    G = state_space(exp)[["theta"], ["voltage"]]
    loop = control.feedback(control.c2d(G, 1e-3, "zoh") * control.c2d(C, 1e-3, "tustin"))
    theta = control.forced_response(loop, T, trace.reference["theta"]).outputs
    np.testing.assert_allclose(trace.plant["theta"], theta, rtol=0, atol=1e-9)
