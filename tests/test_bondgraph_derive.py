"""Derived state equations against independent hand-derived ODEs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from motor_sim.bondgraph import BondGraphError, derive, derive_symbolic, load_model

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"


def _close(actual: np.ndarray, expected: np.ndarray) -> None:
    """Equal to 1e-12 relative to the largest entry (zeros must come out as zeros)."""
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12 * scale)


def _hand_dc_motor(v: dict[str, float]) -> dict[str, np.ndarray]:
    """State space of the geared motor in (i, omega, theta), inputs (V, T_L, i_tach).

    L di/dt = V - R i - k n omega
    (eta n^2 J_m + J_L) domega/dt = eta n k i - (eta n^2 B_m + B_L) omega - T_L - F_c sign(omega)
                                     - k_t i_tach
    For eta = 1 this is the brief's (n^2 J_m + J_L) domega/dt = n k i - (n^2 B_m + B_L) omega ...;
    with losses the rotor's inertia and friction torques also pass the lossy gear (T_out =
    eta n T_in), so they are scaled by eta too (as in the Quanser SRV02 model).
    """
    R, L, k = v["armature_resistance"], v["armature_inductance"], v["torque_constant"]
    Jm, Bm, n = v["rotor_inertia"], v["rotor_viscous_friction"], v["gear_ratio"]
    eta, JL, BL = v["gear_efficiency"], v["load_inertia"], v["load_viscous_friction"]
    kt = v["tach_constant"]
    Jeq = eta * n**2 * Jm + JL
    Beq = eta * n**2 * Bm + BL
    A = np.array([[-R / L, -k * n / L, 0.0], [eta * n * k / Jeq, -Beq / Jeq, 0.0], [0.0, 1.0, 0.0]])
    B = np.array([[1 / L, 0.0, 0.0], [0.0, -1 / Jeq, -kt / Jeq], [0.0, 0.0, 0.0]])
    C = np.array(
        [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, kt, 0.0], [eta * n * k, 0.0, 0.0]]
    )
    return {
        "A": A,
        "B": B,
        "C": C,
        "D": np.zeros((5, 3)),
        "G": np.array([0.0, -1 / Jeq, 0.0]),
        "F": np.array([0.0, 1.0, 0.0]),
    }


RANDOM = {
    "armature_resistance": 2.1,
    "armature_inductance": 0.71e-3,
    "torque_constant": 23.4e-3,
    "rotor_inertia": 9.7e-7,
    "rotor_viscous_friction": 3.3e-5,
    "gear_ratio": 43.0,
    "gear_efficiency": 0.8,
    "load_inertia": 2.5e-3,
    "load_viscous_friction": 1.7e-3,
    "load_coulomb_friction": 0.35,
    "tach_constant": 0.52,
}


@pytest.mark.parametrize(
    "values",
    [None, RANDOM, {**RANDOM, "gear_efficiency": 1.0}],
    ids=["defaults", "random", "random-eta1"],
)
def test_dc_motor_matches_hand_ode(values: dict[str, float] | None) -> None:
    model = load_model(MODELS / "dc_motor.yaml")
    eq = derive(model, values)
    v = {**model.defaults(), **(values or {})}
    assert eq.state_names == ("p_L_a", "p_J_m", "theta")
    assert eq.input_names == ("voltage", "load_torque", "tach_current")
    assert eq.output_names == ("theta", "omega", "current", "tach_voltage", "torque")
    # p_L = L i, p_J = J_m * motor speed = J_m n omega.
    T = np.diag([v["armature_inductance"], v["rotor_inertia"] * v["gear_ratio"], 1.0])
    Ti = np.linalg.inv(T)
    hand = _hand_dc_motor(v)
    _close(Ti @ eq.A @ T, hand["A"])
    _close(Ti @ eq.B, hand["B"])
    _close(eq.C @ T, hand["C"])
    _close(eq.D, hand["D"])
    (fc,) = eq.nonlinear
    assert fc.name == "F_c"
    assert fc.coulomb_level == pytest.approx(v["load_coulomb_friction"], rel=1e-15)
    _close(Ti @ fc.effort_gain, hand["G"])
    _close(fc.flow_state @ T, hand["F"])
    np.testing.assert_array_equal(fc.flow_input, np.zeros(3))
    assert eq.output_nonlinear_gain is not None and not eq.output_nonlinear_gain.any()
    assert eq.input_defaults == {"voltage": 0.0, "load_torque": 0.0, "tach_current": 0.0}


def test_dc_motor_zero_load_inertia_reflects_to_rotor_only() -> None:
    eq = derive(load_model(MODELS / "dc_motor.yaml"))
    # With J_L = 0 the effective inertia is J_m: dp_J/dt = k i - n^2 B_m omega_m / n^2 ... i.e.
    # dp_J/dt = (k / L) p_L - (B_m / J_m) p_J.
    v = load_model(MODELS / "dc_motor.yaml").defaults()
    assert eq.A[1, 0] == pytest.approx(v["torque_constant"] / v["armature_inductance"], rel=1e-12)
    assert eq.A[1, 1] == pytest.approx(-v["rotor_viscous_friction"] / v["rotor_inertia"], rel=1e-12)


def test_dc_motor_steady_state_speed() -> None:
    """At 12 V with no load, omega = k n V / (n^2 (R B_m + k^2)) (a physics sanity check)."""
    model = load_model(MODELS / "dc_motor.yaml")
    eq = derive(model)
    v = model.defaults()
    A2, B2 = eq.A[:2, :2], eq.B[:2, 0]
    x_ss = np.linalg.solve(A2, -B2 * 12.0)
    omega = eq.C[1, :2] @ x_ss
    R, k, Bm, n = (
        v["armature_resistance"],
        v["torque_constant"],
        v["rotor_viscous_friction"],
        v["gear_ratio"],
    )
    assert omega == pytest.approx(k * 12.0 / (n * (R * Bm + k**2)), rel=1e-12)


@pytest.mark.parametrize("J,b,fc", [(1.0, 0.5, 1.5), (10.0, 0.2, 0.7)])
def test_inertia_model(J: float, b: float, fc: float) -> None:
    model = load_model(MODELS / "inertia.yaml")
    eq = derive(model, {"inertia": J, "viscous_friction": b, "coulomb_friction": fc})
    assert eq.state_names == ("p_J", "theta")
    assert eq.input_names == ("voltage", "load_torque")
    # p = J omega: p' = u - b p / J - T_L - F_c sign(p / J); theta' = p / J.
    _close(eq.A, np.array([[-b / J, 0.0], [1 / J, 0.0]]))
    _close(eq.B, np.array([[1.0, -1.0], [0.0, 0.0]]))
    _close(eq.C, np.array([[0.0, 1.0], [1 / J, 0.0], [0.0, 0.0]]))
    _close(eq.D, np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))
    (r,) = eq.nonlinear
    assert r.coulomb_level == fc
    _close(r.flow_state, np.array([1 / J, 0.0]))
    # Friction opposes motion: moving forward it decelerates, moving backward it accelerates.
    forward = eq.derivative(np.array([J * 2.0, 0.0]), np.zeros(2))
    backward = eq.derivative(np.array([-J * 2.0, 0.0]), np.zeros(2))
    assert forward[0] == pytest.approx(-b * 2.0 - fc)
    assert backward[0] == pytest.approx(b * 2.0 + fc)


def test_inertia_default_coulomb_level() -> None:
    (r,) = derive(load_model(MODELS / "inertia.yaml")).nonlinear
    assert r.coulomb_level == 1.5
    assert float(r.law(np.asarray(-0.1))) == -1.5


def test_symbolic_form() -> None:
    sym = derive_symbolic(load_model(MODELS / "inertia.yaml"))
    p, theta = sp.symbols("p_J theta", real=True)
    u, tl = sp.symbols("voltage load_torque", real=True)
    J, b, fc = sp.symbols("inertia viscous_friction coulomb_friction", real=True)
    closed = sym.closed_rhs
    assert sp.simplify(closed[0] - (u - b * p / J - tl - fc * sp.sign(p / J))) == 0
    assert sp.simplify(closed[1] - p / J) == 0
    assert sym.states == (p, theta)
    assert sym.inputs == (u, tl)


def test_parameter_errors_name_the_parameter() -> None:
    model = load_model(MODELS / "dc_motor.yaml")
    with pytest.raises(BondGraphError, match=r"no parameter.*'resistance'"):
        derive(model, {"resistance": 1.0})
    with pytest.raises(BondGraphError, match=r"'armature_resistance' = 0.0 .*\(0, 1e\+06\]"):
        derive(model, {"armature_resistance": 0.0})
    with pytest.raises(BondGraphError, match=r"'gear_efficiency' = 1.5 .*\(0, 1\]"):
        derive(model, {"gear_efficiency": 1.5})


def test_expression_law_resistor(tmp_path: Path) -> None:
    path = tmp_path / "tanh.yaml"
    path.write_text(
        """
name: tanh_friction
parameters:
  m: {value: 2.0, unit: kg, description: "mass", min: 0.0, min_exclusive: true, max: 10.0}
  level: {value: 0.3, unit: N, description: "friction level", min: 0.0, max: 10.0}
elements:
  F: {type: Se, role: command, input: voltage}
  j: {type: "1"}
  M: {type: I, parameter: m}
  Fr: {type: R, law: expression, expression: "level * tanh(flow / 0.01)"}
bonds:
  - {from: F, to: j}
  - {from: j, to: M}
  - {from: j, to: Fr}
outputs:
  v: {flow: j}
  friction: {effort: Fr}
""",
        encoding="utf-8",
    )
    eq = derive(load_model(path))
    (r,) = eq.nonlinear
    assert r.coulomb_level is None
    assert float(r.law(np.asarray(1.0))) == pytest.approx(0.3 * np.tanh(100.0))
    _close(r.effort_gain, np.array([-1.0]))
    assert eq.output_nonlinear_gain is not None
    _close(eq.output_nonlinear_gain, np.array([[0.0], [1.0]]))


def test_a_model_without_nonlinear_resistors_derives(tmp_path) -> None:
    """Found by fuzzing: a purely linear model (Coulomb law removed) must derive too."""
    import numpy as np

    from motor_sim.bondgraph import derive, load_model
    from motor_sim.ode import inertia_ode

    text = (MODELS / "inertia.yaml").read_text().replace("law: coulomb, ", "")
    path = tmp_path / "linear.yaml"
    path.write_text(text)
    values = {"inertia": 2.0, "viscous_friction": 0.5, "coulomb_friction": 0.0}
    eqs = derive(load_model(path), values)
    assert eqs.nonlinear == ()
    ref = inertia_ode(values)
    # p_J = J omega: in (omega, theta) coordinates the dynamics match the ODE.
    T = np.array([[1.0 / values["inertia"], 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(T @ eqs.A @ np.linalg.inv(T), ref.A, rtol=1e-12, atol=1e-15)
