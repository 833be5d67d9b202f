"""The sampled-data bound of the sliding-mode laws (controllers.sampling), checked against the
eigenvalues of the full sampled loop (motor with inductance, exact zero-order hold) and against
the closed loop of the real classes, which must stay bounded below the bound and diverge above."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from controllers.arsmc import ArsmcGains
from controllers.motor_design import voltage_referred_model
from controllers.sampling import (
    LinearPlant,
    euler_max_period,
    loop_matrix,
    loop_max_stable_period,
    loop_radius,
    max_monotone_period,
    max_stable_period,
    reaching_gain,
    sampled_pole,
    sampling_report,
)
from servo_sim.experiment import load_experiment, load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.loop import simulate

MOTOR = config_dir() / "experiments" / "arsmc_motor.yaml"


@pytest.fixture(scope="module")
def motor():
    exp = load_experiment(MOTOR)
    return exp, exp.plant_settings.model_values


def paper_gains(j_v: float, layer: str = "sat", phi: float = 0.5) -> ArsmcGains:
    return ArsmcGains(
        c=5.0,
        k_s=50.0,
        gamma=50.0,
        k=15.01,
        inertia_min=0.5 * j_v,
        inertia_max=1.5 * j_v,
        boundary_layer=layer,
        boundary_width=phi,
    )


def full_loop_radius(values: dict, period: float, gains: ArsmcGains, j_hat: float, l_scale: float):
    """Spectral radius of the sampled loop (i, omega, theta) with the law's linear part."""
    r, k, n = values["armature_resistance"], values["torque_constant"], values["gear_ratio"]
    inductance = values["armature_inductance"] * l_scale
    j_eq = n * n * values["rotor_inertia"]
    b_eq = n * n * values["rotor_viscous_friction"]
    a = np.array(
        [[-r / inductance, -k * n / inductance, 0.0], [n * k / j_eq, -b_eq / j_eq, 0.0], [0, 1, 0]]
    )
    b = np.array([[1.0 / inductance], [0.0], [0.0]])
    m = expm(np.block([[a, b], [np.zeros((1, 4))]]) * period)
    phi, gamma = m[:3, :3], m[:3, 3:]
    g = reaching_gain(gains)
    # u = J_hat (-c e') - g (c e + e') with the reference at rest (its terms are forcing only).
    feedback = np.array([[0.0, -j_hat * gains.c - g, -g * gains.c]])
    return float(np.max(np.abs(np.linalg.eigvals(phi + gamma @ feedback))))


def test_bound_formulas_agree_with_their_limits() -> None:
    j, g, b = 0.02, 80.0, 2.7
    assert max_stable_period(j, g, 0.0) == pytest.approx(2 * j / g)
    assert max_stable_period(j, g, 1e-9) == pytest.approx(2 * j / g, rel=1e-9)
    assert euler_max_period(j, g, b) < max_stable_period(j, g, b)  # Euler is conservative
    assert sampled_pole(j, g, b, max_stable_period(j, g, b)) == pytest.approx(-1.0)
    assert sampled_pole(j, g, b, max_monotone_period(j, g, b)) == pytest.approx(0.0, abs=1e-12)
    assert math.isinf(max_stable_period(j, 1.0, 2.0))  # damping alone out-runs the gain


@pytest.mark.parametrize("layer", ["sign", "sat"])
@pytest.mark.parametrize("j_ratio", [0.5, 1.0, 1.5])
def test_bound_is_the_full_sampled_loop_limit_as_the_inductance_vanishes(motor, layer, j_ratio):
    """The first-order bound (inductance neglected, as the law's design does) equals the
    stability limit of the full 3-state sampled loop as L -> 0, for any J_hat in its bounds, and
    underestimates it with the real L (the current's lag softens each held step)."""
    _, values = motor
    model = voltage_referred_model(values)
    gains = paper_gains(model.inertia, layer)
    bound = max_stable_period(model.inertia, reaching_gain(gains), model.damping)
    j_hat = j_ratio * model.inertia

    def critical(l_scale: float) -> float:
        return brentq(
            lambda t: full_loop_radius(values, t, gains, j_hat, l_scale) - 1.0, 1e-5, 5e-3
        )

    assert critical(1e-3) == pytest.approx(bound, rel=5e-3)
    assert bound < critical(1.0) < 1.5 * bound


def test_the_paper_gains_at_1khz_are_past_the_bound_and_10khz_is_well_inside(motor) -> None:
    _, values = motor
    model = voltage_referred_model(values)
    sign = sampling_report(paper_gains(model.inertia, "sign"), model.inertia, model.damping, 1e-3)
    assert sign.max_stable_period < 1e-3 and not sign.stable  # k_s T/J = 2.5 > 2
    assert 1e-3 * 50.0 / model.inertia == pytest.approx(2.51, abs=0.01)
    sat = sampling_report(paper_gains(model.inertia, "sat"), model.inertia, model.damping, 1e-4)
    assert sat.stable and 0.5 < sat.pole < 0.7  # positive pole: no period-2 ringing
    assert sat.max_stable_period > 4.5 * 1e-4


@pytest.mark.parametrize("layer", ["sign", "sat"])
@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_the_real_closed_loop_breaks_just_past_the_bound(motor, layer, factor) -> None:
    """The ARSMC with no clamps on the plant with a vanishing inductance, 0.9 and 1.1 times the
    bound of its linear gain. sign(s): bounded chatter below, exponential divergence above (the
    switching term is bounded, the unstable -k_s s is not). sat(s/phi): below, s stays deep in
    the layer; above, s is thrown out of it (|s| > phi, where the gain falls back to k_s and a
    period-2 limit cycle of tens of volts sets in)."""
    _, values = motor
    model = voltage_referred_model(values)
    gains = paper_gains(model.inertia, layer)
    bound = max_stable_period(model.inertia, reaching_gain(gains), model.damping)
    run = load_experiments(
        MOTOR,
        {
            "duration": 1.0,
            "plant.period": round(factor * bound, 9),
            "plant.saturation_enabled": False,
            "plant.model.armature_inductance": values["armature_inductance"] * 1e-3,
            "controllers.0.gains.boundary_layer": layer,
            "controllers.0.gains.u_min": -math.inf,
            "controllers.0.gains.u_max": math.inf,
        },
    )[0]
    s = simulate(run).signals["arsmc_controller"]["s"]
    late = np.max(np.abs(s[len(s) // 2 :]))
    phi = gains.boundary_width
    if layer == "sign":
        assert (late < 10.0) if factor < 1.0 else (late > 1e6)
    else:
        assert (late < 0.1 * phi) if factor < 1.0 else (late > phi)


# --- The exact sampled loop, inductance included (what the digital-rates claim predicts with) ---

#: Table 1 of the paper (Maxon A-max 26 110961, gearhead 110396), SI units.
TABLE_1 = {
    "R": 3.13,  # ohm
    "L": 0.333e-3,  # H
    "k": 16.8e-3,  # N m/A = V s/rad
    "J_m": 13.2e-7,  # kg m^2
    "n": 81.0,
    "I_N": 1.08,  # A, nominal current
    "T_N": 17.4e-3,  # N m, nominal torque
    "V": 6.0,  # V, the assumed nominal voltage of the no-load point (config/motor_sim.yaml)
}


def table_1_friction() -> float:
    """B_m from the no-load current: I_0 = I_N - T_N/k, w_0 = (V - R I_0)/k, B = k I_0/w_0."""
    t = TABLE_1
    i_0 = t["I_N"] - t["T_N"] / t["k"]
    return t["k"] * i_0 / ((t["V"] - t["R"] * i_0) / t["k"])


def independent_limit(g: float, friction: float, j_hat_ratio: float = 1.0) -> float:
    """The stability limit (s) of u = J_hat w - g s around the ZOH motor in (i, omega, theta),
    built here from Table 1 with scipy.signal.cont2discrete and numpy eigvals, by bisection."""
    from scipy.signal import cont2discrete

    t = TABLE_1
    r, ind, k, n = t["R"], t["L"], t["k"], t["n"]
    j, b = n * n * t["J_m"], n * n * friction  # at the output shaft
    j_v, c = r * j / (n * k), 5.0
    a = np.array([[-r / ind, -k * n / ind, 0.0], [n * k / j, -b / j, 0.0], [0.0, 1.0, 0.0]])
    bu = np.array([[1.0 / ind], [0.0], [0.0]])
    gain = np.array([[0.0, -(j_hat_ratio * j_v * c + g), -g * c]])  # u on (i, omega, theta)

    def radius(period: float) -> float:
        ad, bd, *_ = cont2discrete((a, bu, np.eye(3), np.zeros((3, 1))), period, method="zoh")
        return float(np.max(np.abs(np.linalg.eigvals(ad + bd @ gain))))

    low, high = 1e-4, 2e-3
    assert radius(low) < 1.0 < radius(high)
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if radius(mid) < 1.0 else (low, mid)
    return 0.5 * (low + high)


def study_report(layer: str, overrides: dict | None = None):
    """What the digital study computes for the Figs 17/18 law with ``layer`` at 1 kHz."""
    from servo_sim.tools.digital_study import case_report

    more = {"plant.period": 1e-3, "controllers.0.gains.boundary_layer": layer}
    return case_report(load_experiments(MOTOR, {**more, **(overrides or {})})[0])


@pytest.mark.parametrize(("layer", "g"), [("sign", 50.0), ("sat", 80.02)])
def test_the_exact_loop_limit_equals_an_independent_computation_from_table_1(
    motor, layer, g
) -> None:
    """The study's limit (the plant's derived state equations, expm, brentq) against one built
    here from Table 1 (cont2discrete, bisection; other states: current, not flux linkage)."""
    _, values = motor
    assert values["rotor_viscous_friction"] == pytest.approx(table_1_friction(), rel=1e-6)
    report = study_report(layer)
    assert report.gain == pytest.approx(g)
    expected = independent_limit(g, table_1_friction())
    assert report.loop_max_stable_period == pytest.approx(expected, rel=1e-6)
    # about 1.0 ms with sign and 0.70 ms with sat (the review's 0.994 and 0.701 ms were on
    # the double-damping motor: the next test)
    rough = {"sign": 1.0e-3, "sat": 0.70e-3}[layer]
    assert report.loop_max_stable_period == pytest.approx(rough, rel=0.01)
    j_v = voltage_referred_model(values).inertia
    at_1khz = full_loop_radius(dict(values), 1e-3, paper_gains(j_v, layer), j_v, 1.0)
    assert report.loop_radius == pytest.approx(at_1khz, rel=1e-9)
    assert report.loop_stable is False and report.min_loop_stable_rate == pytest.approx(
        1.0 / report.loop_max_stable_period
    )


@pytest.mark.parametrize(("layer", "review"), [("sign", 0.994e-3), ("sat", 0.701e-3)])
def test_the_exact_loop_limit_is_the_reviews_on_the_double_damping_motor(layer, review) -> None:
    """The fidelity review computed 0.994 ms (sign) and 0.701 ms (sat) with L on the motor that
    counted B = J_m/tau_m as friction (config/motor_sim_double_damping.yaml)."""
    double = {"plant.model.rotor_viscous_friction": 0.0000898}
    report = study_report(layer, double)
    assert report.loop_max_stable_period == pytest.approx(review, abs=0.0015e-3)
    assert report.loop_max_stable_period == pytest.approx(
        independent_limit(report.gain, 0.0000898), rel=1e-6
    )


@pytest.mark.parametrize("layer", ["sign", "sat"])
def test_the_first_order_bound_is_the_artanh_formula_of_table_1(layer) -> None:
    """max_stable_period beside it is (2 J_v/b_v) artanh(b_v/g), J_v and b_v from Table 1."""
    t, b_m = TABLE_1, table_1_friction()
    j_v = t["R"] * t["n"] * t["J_m"] / t["k"]  # R n^2 J_m/(n k)
    b_v = t["R"] * t["n"] * b_m / t["k"] + t["k"] * t["n"]
    report = study_report(layer)
    expected = 2.0 * j_v / b_v * math.atanh(b_v / report.gain)
    assert report.max_stable_period == pytest.approx(expected, rel=1e-9)
    assert report.loop_max_stable_period > 1.25 * report.max_stable_period  # L lengthens it


@pytest.mark.parametrize("layer", ["sign", "sat"])
def test_the_exact_loop_goes_unstable_on_a_real_eigenvalue_at_minus_one(layer) -> None:
    """At the limit the critical mode is a period-2 oscillation (a real eigenvalue at -1), and
    J_hat anywhere in its bounds [0.5, 1.5] J_v moves the limit by less than 0.1 %."""
    from servo_sim.tools.digital_study import linear_plant

    exp = load_experiment(MOTOR)
    model = voltage_referred_model(exp.plant_settings.model_values)
    plant, gains = linear_plant(exp), paper_gains(model.inertia, layer)
    limit = loop_max_stable_period(plant, gains)
    eigenvalues = np.linalg.eigvals(loop_matrix(plant, gains, limit))
    critical = eigenvalues[np.argmax(np.abs(eigenvalues))]
    assert critical.real == pytest.approx(-1.0, abs=1e-6) and abs(critical.imag) < 1e-9
    for ratio in (0.5, 1.5):
        other = loop_max_stable_period(plant, gains, ratio * model.inertia)
        assert other == pytest.approx(limit, rel=1e-3)


@pytest.mark.parametrize("layer", ["sign", "sat"])
@pytest.mark.parametrize("factor", [0.97, 1.03])
def test_the_real_closed_loop_with_the_inductance_breaks_at_the_exact_limit(motor, layer, factor):
    """The nonlinear bracket: the Arsmc class on the plant with its real inductance, no clamps,
    at 0.97 and 1.03 times the exact loop's limit. sign(s): bounded chatter below, exponential
    divergence above; sat(s/phi): deep in the layer below, thrown out of it above."""
    exp, _ = motor
    report = study_report(layer)
    period = round(factor * report.loop_max_stable_period, 9)
    run = load_experiments(
        MOTOR,
        {
            "duration": 1.0,
            "plant.period": period,
            "plant.saturation_enabled": False,
            "controllers.0.gains.boundary_layer": layer,
            "controllers.0.gains.u_min": -math.inf,
            "controllers.0.gains.u_max": math.inf,
        },
    )[0]
    s = simulate(run).signals["arsmc_controller"]["s"]
    late = np.max(np.abs(s[len(s) // 2 :]))
    phi = float(exp.controllers[0].gains["boundary_width"])
    if layer == "sign":
        assert (late < 10.0) if factor < 1.0 else (late > 1e6)
    else:
        assert (late < 0.1 * phi) if factor < 1.0 else (late > phi)


def test_the_exact_loop_edge_cases() -> None:
    """An unstable continuous loop has limit 0, a loop that never breaks inf; a command that
    feeds through to theta or omega is refused."""
    from servo_sim.tools.digital_study import linear_plant

    exp = load_experiment(MOTOR)
    plant = linear_plant(exp)
    model = voltage_referred_model(exp.plant_settings.model_values)
    gains = paper_gains(model.inertia, "sign")
    flipped = LinearPlant(plant.a, -plant.b, plant.theta_row, plant.omega_row)  # positive feedback
    assert loop_max_stable_period(flipped, gains) == 0.0
    slow = ArsmcGains(c=5.0, k_s=0.5, gamma=0.0, k=0.0, inertia_min=1e-3, inertia_max=1e-3)
    assert math.isinf(loop_max_stable_period(plant, slow, longest=1e-2))
    with pytest.raises(ValueError, match="period"):
        loop_radius(plant, gains, 0.0)
    with pytest.raises(ValueError, match="LinearPlant"):
        LinearPlant(plant.a, plant.b[:2], plant.theta_row, plant.omega_row)
