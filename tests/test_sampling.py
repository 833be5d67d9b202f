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
    euler_max_period,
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
