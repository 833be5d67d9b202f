"""The ARSMC of Fig 16 as a bond graph equals the block-form ARSMC: in continuous time (boundary
layer, tight ODE solutions of both), sampled (against controllers/arsmc.py with the same update
order), and the motor part of the loop keeps its energy balance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.arsmc import projected_rate
from controllers.base import Measurement, Reference
from controllers.registry import make_law
from motor_sim.bondgraph import load_model
from motor_sim.bondgraph.general import derive_general
from motor_sim.ode import dc_motor_ode
from motor_sim.rk4 import RungeKutta4Stepper
from servo_sim.experiment import load_experiments
from servo_sim.sim.loop import simulate
from tests.test_bondgraph_signals import _power_balance

ROOT = Path(__file__).resolve().parents[1]
LOOP = ROOT / "config" / "models" / "arsmc_loop.yaml"
EXPERIMENT = ROOT / "config" / "experiments" / "arsmc_motor_bond_graph.yaml"
DURATION = 0.5  # s: J_hat reaches its upper bound at 0.06 s (the projection acts)


def _reference(t: float) -> tuple[float, float, float]:
    return np.sin(t), np.cos(t), -np.sin(t)


def _block_rhs(p: dict[str, float], c=5.0, k_s=50.0, k=15.01, phi=0.5, gamma=50.0):
    """Block-form loop: motor ODE (i, omega, theta) + continuous ARSMC with J_hat as a state."""
    motor = dc_motor_ode(p)
    j_min, j_max = p["inertia_min"], p["inertia_max"]

    def rhs(t, z):
        x, j_hat = z[:3], z[3]
        th_d, om_d, acc_d = _reference(t)
        e, e_dot = x[2] - th_d, x[1] - om_d
        s = c * e + e_dot
        w = acc_d - c * e_dot
        u = j_hat * w - k_s * s - k * min(max(s / phi, -1.0), 1.0)
        v = min(max(u, -p["u_max"]), p["u_max"])
        dx = motor.A @ x + motor.B @ np.array([v, 0.0])
        return [*dx, projected_rate(-gamma * s * w, j_hat, j_min, j_max)]

    return rhs


def _solve(f, z0):
    t = np.linspace(0.0, DURATION, 201)
    sol = solve_ivp(f, (0.0, DURATION), z0, "DOP853", t_eval=t, rtol=1e-12, atol=1e-13)
    assert sol.success
    return t, sol.y


@pytest.fixture(scope="module")
def loop():
    model = load_model(LOOP)
    return model, derive_general(model), model.resolve_values()


def u_of(t: float) -> np.ndarray:
    """Inputs of arsmc_loop at ``t``: load torque, then theta_d, omega_d, accel_d."""
    return np.array([0.0, *_reference(t)])


def _bg_initial(eqs, p, theta0=0.2):
    x0 = eqs.initial_state.copy()
    x0[eqs.state_names.index("theta_m")] = theta0
    return x0


def test_continuous_bond_graph_arsmc_equals_the_block_form(loop) -> None:
    _, eqs, p = loop
    x0 = _bg_initial(eqs, p)
    t, x = _solve(lambda t, x: eqs.derivative(x, u_of(t)), x0)
    _, z = _solve(_block_rhs(p), [0.0, 0.0, 0.2, p["inertia_estimate_initial"]])
    out = np.array([eqs.outputs(x[:, k], u_of(t[k])) for k in range(len(t))])
    theta = out[:, eqs.output_names.index("theta")]
    j_hat = out[:, eqs.output_names.index("inertia_estimate")]
    # tolerance: the solvers step over the kinks (sat, clamp, projection) at slightly different
    # times; measured 1.4e-10 (J_hat at its bound), far below the 1e-6 a gain change makes
    assert np.max(np.abs(theta - z[2])) <= 1e-8
    assert np.max(np.abs(j_hat - z[3])) <= 1e-9
    assert np.max(j_hat) == pytest.approx(p["inertia_max"], rel=1e-8)  # the projection acted


def test_continuous_check_fails_for_another_gain(loop) -> None:
    _, eqs, p = loop
    x0 = _bg_initial(eqs, p)
    _, x = _solve(lambda t, x: eqs.derivative(x, u_of(t)), x0)
    _, z = _solve(_block_rhs(p, k_s=55.0), [0.0, 0.0, 0.2, p["inertia_estimate_initial"]])
    assert np.max(np.abs(x[eqs.state_names.index("theta_m")] - z[2])) > 1e-6


def test_rk4_on_the_loop_against_the_tight_reference(loop) -> None:
    """The stated general integrator (RK4, input held per 1 ms period, 10 substeps) on Fig 16."""
    _, eqs, p = loop
    x = _bg_initial(eqs, p)
    period, steps = 1e-3, 200  # the first 0.2 s: the transient, where the error is largest
    stepper = RungeKutta4Stepper(eqs, period, 10)
    # the references are held per period (ZOH, as the plant holds its command); compare with the
    # reference solution at the same held inputs

    def held(t, x):
        return eqs.derivative(x, np.array([0.0, *_reference(np.floor(t / period) * period)]))

    ref = solve_ivp(
        held, (0, steps * period), x, "DOP853", rtol=1e-12, atol=1e-13, max_step=period / 4
    ).y[:, -1]
    for k in range(steps):
        x = stepper.step(x, np.array([0.0, *_reference(k * period)]))
    theta = eqs.state_names.index("theta_m")
    assert abs(x[theta] - ref[theta]) <= 1e-6  # measured 1.0e-7 rad after 0.2 s (phi = 0.5)


def test_sampled_bond_graph_arsmc_equals_arsmc_py() -> None:
    """Same measurements into both laws: the bond graph with the 'euler' rule reproduces the
    block law's commands (u from the current J_hat, then the clipped Euler step)."""
    exp = load_experiments(EXPERIMENT, {"duration": DURATION})[0]
    block_exp = load_experiments(
        ROOT / "config" / "experiments" / "arsmc_motor.yaml", {"duration": DURATION}
    )[0]
    gains = block_exp.controllers[0].gains  # sat(s/phi), phi = 0.5 rad/s, as the bond graph
    block = make_law("arsmc", gains)
    law = make_law("bond_graph", exp.controllers[0].gains)
    trace = simulate(exp)
    t = trace.stamp_ns * 1e-9
    u_bg, u_block, j_bg = [], [], []
    for k in range(len(t)):
        m = Measurement(trace.plant["theta"][k], trace.plant["omega"][k])
        r = Reference(*(trace.reference[q][k] for q in ("theta", "omega", "accel")))
        u_bg.append(law.update(t[k], m, r))
        u_block.append(block.update(t[k], m, r))
        j_bg.append(law.signals["inertia_estimate"])
        assert j_bg[-1] == pytest.approx(block.signals["J_hat"], rel=1e-12)
    assert np.max(np.abs(np.subtract(u_bg, u_block))) <= 1e-12 * 12.0
    np.testing.assert_array_equal(u_bg, trace.commands["bond_graph_controller"])  # = in the run
    assert max(j_bg) == pytest.approx(gains["inertia_max"], rel=1e-12)  # the clip acted


MOTOR_PART = ["j_elec", "R_a", "L_a", "emf", "j_motor", "J_m", "B_m", "gear", "j_load", "J_L"]
MOTOR_PART += ["B_L", "F_c"]


def test_motor_part_energy_balance_of_the_arsmc_loop() -> None:
    worst, scale = _power_balance(
        load_model(LOOP), MOTOR_PART, [("drive", "j_elec")], [("j_load", "T_L")]
    )
    assert scale > 1e-3 and worst <= 1e-12 * scale


def test_one_call_outputs_and_derivative_equal_the_two_numpy_calls(loop) -> None:
    """The float form the euler law steps with gives, bit for bit, the outputs and x' of the
    numpy methods (the modulations evaluated once instead of twice)."""
    _, eqs, _ = loop
    rng = np.random.default_rng(7)
    for _ in range(50):
        x = rng.normal(size=eqs.n_states) * 3.0
        u = rng.normal(size=len(eqs.input_names)) * 3.0
        both = np.array(eqs.outputs_and_derivative(x.tolist(), u.tolist()), dtype=float)
        y, dx = eqs.outputs(x, u), eqs.derivative(x, u)
        assert both.tobytes() == np.concatenate([y, dx]).tobytes()
