"""The stepper's fast paths (quiet periods in one map, Taylor event search) against slow ones."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from motor_sim import models
from motor_sim.integrator import ExactStepper, zoh_matrices
from motor_sim.ode import dc_motor_ode, inertia_ode
from motor_sim.plant import Plant

DC_MOTOR = Path(__file__).resolve().parents[1] / "config" / "models" / "dc_motor.yaml"


def _motor_with_load_friction():
    return dc_motor_ode({**models.load(DC_MOTOR).defaults(), "load_coulomb_friction": 0.02})


def _drive(plant: Plant, steps: int) -> np.ndarray:
    """Stick-slip drive: a sine whose amplitude crosses the friction level, with an offset."""
    out = np.empty((steps, 2))
    for k in range(steps):
        t = k * plant.period
        plant.step(2.5 * math.sin(5.0 * t) + 0.3 * math.sin(0.7 * t))
        s = plant.sample()
        out[k] = s.theta, s.omega
    return out


def _twins(eqs, period: float, substeps: int) -> tuple[Plant, Plant]:
    fast = Plant(eqs, period, substeps=substeps)
    slow = Plant(eqs, period, substeps=substeps)
    slow.stepper = ExactStepper(eqs, slow.period, substeps, skip_quiet=False)
    return fast, slow


@pytest.mark.parametrize("substeps", [1, 10])
def test_quiet_periods_by_one_map_equal_stepping_every_substep(substeps: int) -> None:
    eqs = inertia_ode({"inertia": 1.0, "viscous_friction": 0.5, "coulomb_friction": 1.5})
    fast, slow = _twins(eqs, 1e-3, substeps)
    a, b = _drive(fast, 5000), _drive(slow, 5000)
    # Both stick and slip: the drive crosses the friction level many times.
    assert np.count_nonzero(a[:, 1] == 0.0) > 100
    assert fast.stepper.events == slow.stepper.events > 5
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_quiet_periods_equal_every_substep_on_the_motor_with_load_friction() -> None:
    eqs = _motor_with_load_friction()
    fast, slow = _twins(eqs, 1e-3, 10)
    a, b = _drive(fast, 3000), _drive(slow, 3000)
    assert fast.stepper.events == slow.stepper.events > 4
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())


@pytest.mark.parametrize("stuck", [False, True])
def test_taylor_propagator_is_the_exact_solution(stuck: bool) -> None:
    values = {"inertia": 2.0, "viscous_friction": 0.7, "coulomb_friction": 1.5}
    stepper = ExactStepper(inertia_ode(values), 1e-3, 10)
    key = frozenset({0}) if stuck else frozenset()
    A, B = stepper._dynamics(key)
    x, v = np.array([0.3, -1.2]), np.array([0.8, 0.1, 1.5])
    at = stepper._propagator(x, v, key)
    for tau in (0.0, 1.3e-6, 3.7e-5, 1e-4):
        phi, gamma = zoh_matrices(A, B, tau)
        np.testing.assert_allclose(at(tau), phi @ x + gamma @ v, rtol=1e-14, atol=1e-16)


def test_dc_motor_with_load_friction_propagates_exactly() -> None:
    eqs = _motor_with_load_friction()
    stepper = ExactStepper(eqs, 1e-3, 10)
    A, B = stepper._dynamics(frozenset())
    x = np.array([0.1, 2.0, 0.3])[: eqs.n_states]
    v = np.array([6.0, 0.0, 0.02])
    at = stepper._propagator(x, v, frozenset())
    for tau in (2e-5, 7e-5):
        phi, gamma = zoh_matrices(A, B, tau)
        np.testing.assert_allclose(at(tau), phi @ x + gamma @ v, rtol=1e-13, atol=1e-15)
