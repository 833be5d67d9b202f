"""The plant against independent answers: eigen-decomposition solutions, steady states, and
closed-form stick/slip of Coulomb friction."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from motor_sim import models
from motor_sim.ode import dc_motor_ode, inertia_ode
from motor_sim.plant import Plant, PlantError
from motor_sim.plant_settings import build_plant, resolve_settings

CONFIG = Path(__file__).resolve().parents[1] / "config"

DC_MOTOR = CONFIG / "models" / "dc_motor.yaml"
INERTIA = CONFIG / "models" / "inertia.yaml"


def paper_values() -> dict[str, float]:
    return models.load(DC_MOTOR).defaults()


def eigen_step_response(A: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """x(t) from rest for x' = A x + b, through the eigen-decomposition (no expm, no ZOH)."""
    lam, V = np.linalg.eig(A)
    w = np.linalg.solve(V, b)
    phi = np.array([(np.expm1(e * t) / e) if e != 0 else t for e in lam])
    return np.real(V @ (phi * w))


@pytest.mark.parametrize("period", [1e-4, 1e-3, 1e-2])
@pytest.mark.parametrize("source", ["bond_graph", "ode"])
def test_open_loop_step_matches_analytic_solution(period: float, source: str) -> None:
    values = paper_values()
    values["load_inertia"] = 2e-4
    values["load_viscous_friction"] = 1e-3
    eqs = models.equations(DC_MOTOR, values, source)
    plant = Plant(eqs, period)
    ref = dc_motor_ode(values)  # independent coordinates: (current, omega, theta)
    volts = 6.0
    b = ref.B @ np.array([volts, 0.0])
    worst = 0.0
    for _ in range(round(0.2 / period)):
        plant.step(volts)
        s = plant.sample()
        x = eigen_step_response(ref.A, b, s.t)
        got = np.array([s.current, s.omega, s.theta])
        worst = max(worst, float(np.max(np.abs(got - x) / np.maximum(np.abs(x), 1e-3))))
    assert worst < 1e-9


@pytest.mark.parametrize("friction", [0.0, 0.05])
def test_no_load_speed_is_v_over_nke_corrected_for_friction(friction: float) -> None:
    values = paper_values()
    values["load_viscous_friction"] = friction
    eqs = models.equations(DC_MOTOR, values)
    plant = Plant(eqs, 1e-3)
    for _ in range(1000):
        plant.step(6.0)
    R, k, n = values["armature_resistance"], values["torque_constant"], values["gear_ratio"]
    B_eq = n * n * values["rotor_viscous_friction"] + friction
    expected = 6.0 / (k * n + R * B_eq / (n * k))
    assert plant.sample().omega == pytest.approx(expected, rel=1e-9)
    assert expected < 6.0 / (n * k)


def _settled_step(param_file: Path, volts: float = 6.0) -> tuple[float, float, float]:
    """Speed per volt, 63 % rise time (s) and current (A) of an open-loop step on a parameter file's
    plant, from the simulated response (1 ms samples, the rise time interpolated)."""
    settings = resolve_settings({**_param_file(param_file), "duration": 1.0})
    plant = build_plant(settings)
    t, w = [0.0], [0.0]
    for _ in range(400):
        plant.step(volts)
        s = plant.sample()
        t.append(s.t)
        w.append(s.omega)
    final = w[-1]
    rise = float(np.interp(0.632 * final, w, t))
    return final / volts, rise, plant.sample().current


def test_default_motor_is_the_physical_one() -> None:
    # Issue 24: the default settles at 0.70-0.75 rad/s per V with a slow time constant of
    # 13.5-15.5 ms (the double-damping reading gives 0.368 and 7.3 ms and fails both).
    gain, tau, _ = _settled_step(CONFIG / "motor_sim.yaml")
    assert 0.70 <= gain <= 0.75
    assert 13.5e-3 <= tau <= 15.5e-3


def test_paper_literal_reading_is_eqs_1_and_2_as_printed() -> None:
    # An independent integration of eqs (1)-(2) exactly as printed (gear factor N2/N1 = 1/81 on
    # both couplings, J = J_m, B = J_m/tau_m), not through the bond graph.
    from scipy.integrate import solve_ivp

    R, L, k, J, B, g = 3.13, 0.333e-3, 16.8e-3, 13.2e-7, 8.98e-5, 1 / 81  # B: "0.898", in SI

    def rhs(_t, x):
        i, w = x
        return [(6.0 - R * i - k * w * g) / L, (k * i * g - B * w) / J]

    ref = solve_ivp(rhs, (0, 0.4), [0.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True)
    w_ref = ref.sol(np.linspace(0, 0.4, 401))[1]
    gain, tau, _ = _settled_step(CONFIG / "motor_sim_paper_literal.yaml")
    assert gain == pytest.approx(w_ref[-1] / 6.0, rel=1e-6)
    assert gain == pytest.approx(0.738, rel=0.01)
    assert tau == pytest.approx(14.7e-3, rel=0.02)


def test_double_damping_reading_halves_gain_and_time_constant() -> None:
    # The old default: B = J_m/tau_m counted beside the physical back-EMF k n omega. The unloaded
    # motor at 6 V then draws 0.96 A of its 1.08 A nominal current.
    gain, tau, current = _settled_step(CONFIG / "motor_sim_double_damping.yaml")
    assert gain == pytest.approx(0.368, rel=0.01)
    assert tau == pytest.approx(7.3e-3, rel=0.03)
    assert current == pytest.approx(0.9565, abs=1e-3)


def test_default_motor_draws_the_datasheet_no_load_current() -> None:
    _, _, current = _settled_step(CONFIG / "motor_sim.yaml")
    i_0 = 1.08 - 17.4e-3 / 16.8e-3
    assert current == pytest.approx(i_0, rel=1e-6)


def _param_file(path):
    from motor_sim.ros_params import load_node_parameters

    params = load_node_parameters(path, "motor_sim")
    params["model_file"] = str(path.parent / params["model_file"])
    return params


def test_coulomb_friction_stops_at_the_closed_form_time_and_sticks() -> None:
    # J w' = u - b w - F sign(w) from w = 2 with u = 1 < F: w = -1 + 3 exp(-t/2) until it
    # stops at t = 2 ln 3, then friction holds it (|u| < F).
    eqs = inertia_ode({"inertia": 1.0, "viscous_friction": 0.5, "coulomb_friction": 1.5})
    plant = Plant(eqs, 1e-3, substeps=1, initial={"omega": 2.0})
    t_stop = 2.0 * math.log(3.0)
    theta_stop = -t_stop + 6.0 * (1.0 - math.exp(-0.5 * t_stop))
    for _ in range(3000):
        plant.step(1.0)
        s = plant.sample()
        if s.t < t_stop - 1e-3:
            assert s.omega == pytest.approx(-1.0 + 3.0 * math.exp(-0.5 * s.t), rel=1e-10)
    assert plant.sample().omega == 0.0
    assert plant.sample().theta == pytest.approx(theta_stop, rel=1e-12)


def test_coulomb_friction_breaks_away_when_the_drive_exceeds_it() -> None:
    eqs = inertia_ode({"inertia": 2.0, "viscous_friction": 0.0, "coulomb_friction": 1.5})
    plant = Plant(eqs, 1e-3)
    for _ in range(100):
        plant.step(1.4)
    assert plant.sample().omega == 0.0
    for _ in range(1000):
        plant.step(2.0)
    assert plant.sample().omega == pytest.approx((2.0 - 1.5) / 2.0 * 1.0, rel=1e-12)


def _sampled_from_state(plant: Plant) -> list[float]:
    """The sample's outputs computed from the state alone: C x + D u (an independent path)."""
    eqs = plant.eqs
    y = eqs.C @ plant.x + eqs.D @ plant._u
    s = plant.sample()
    names = {"theta": s.theta, "omega": s.omega, "current": s.current, "torque": s.torque}
    return [(names[q], float(y[eqs.output_index(q)])) for q in names if q in eqs.output_names]


@pytest.mark.parametrize("coulomb", [0.0, 1.5])
def test_outputs_from_the_step_product_equal_c_x_plus_d_u(coulomb: float) -> None:
    """The outputs the step's own product gives (linear model, quiet Coulomb periods) are the
    outputs of the new state, through slip, stick (0.4 V < F_c) and breakaway, to round-off;
    a state set from outside is sampled from that state."""
    if coulomb:
        eqs = inertia_ode({"inertia": 1.0, "viscous_friction": 0.5, "coulomb_friction": coulomb})
    else:
        eqs = dc_motor_ode(paper_values())
    plant = Plant(eqs, 1e-3, initial={"omega": 2.0})
    commands = [np.sin(k / 50.0) * 3.0 for k in range(600)] + [0.4] * 300 + [3.0] * 300
    for u in commands:
        plant.step(u)
        for got, want in _sampled_from_state(plant):
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
    plant.x = plant.x + 1.0
    for got, want in _sampled_from_state(plant):
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_bond_graph_and_ode_plants_give_the_same_samples() -> None:
    values = {**models.load(INERTIA).defaults(), "inertia": 3.0}
    a = Plant(models.equations(INERTIA, values, "bond_graph"), 1e-3, initial={"omega": 1.0})
    b = Plant(models.equations(INERTIA, values, "ode"), 1e-3, initial={"omega": 1.0})
    for k in range(5000):
        u = 2.0 * math.sin(1e-3 * k)
        a.step(u)
        b.step(u)
        sa, sb = a.sample(), b.sample()
        assert sa.theta == pytest.approx(sb.theta, rel=1e-12, abs=1e-12)
        assert sa.omega == pytest.approx(sb.omega, rel=1e-12, abs=1e-12)


def test_saturation_clamps_and_non_finite_commands_hold_the_last_voltage() -> None:
    plant = Plant(models.equations(DC_MOTOR, paper_values()), 1e-3, voltage_max=6.0)
    assert plant.step(100.0) == 6.0
    assert plant.step(-3.0) == -3.0
    assert plant.step(math.nan) == -3.0
    assert plant.step(math.inf) == -3.0
    assert (plant.rejected_commands, plant.clamped_commands) == (2, 1)
    assert np.all(np.isfinite(plant.x))


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"period": -1e-3}, "period"),
        ({"voltage_max": 0.0}, "voltage_max"),
        ({"timing_mode": "fast"}, "timing_mode"),
        ({"model.armature_resistance": 0.0}, "model.armature_resistance"),
        ({"model.rotor_inertia": -1.0}, "model.rotor_inertia"),
        ({"model.gear_ratio": 0.0}, "model.gear_ratio"),
        ({"model.armature_inductance": float("nan")}, "model.armature_inductance"),
        ({"model.no_such": 1.0}, "model.no_such"),
    ],
)
def test_bad_plant_parameters_are_rejected_with_their_name(params: dict, name: str) -> None:
    with pytest.raises(PlantError, match=rf"^{name}: "):
        resolve_settings({"model_file": str(DC_MOTOR), **params})
