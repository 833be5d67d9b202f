"""motor_sim.roots.brentq returns exactly what scipy.optimize.brentq returns (it replaces it to
keep scipy.optimize's import out of every friction run)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize

from motor_sim import integrator
from motor_sim.roots import RootError, brentq
from servo_sim.experiment import load_experiments
from servo_sim.sim.loop import simulate

EXPERIMENTS = Path(__file__).resolve().parents[1] / "config" / "experiments"

CASES = [
    (lambda x: x**3 - 2 * x - 5, 2.0, 3.0),
    (lambda x: math.cos(x) - x, 0.0, 1.0),
    (lambda x: math.exp(x) - 1e3, 0.0, 10.0),
    (lambda x: (x - 1e-7) * (1 + x**2), 0.0, 1e-3),
    (lambda x: math.atan(1e6 * (x - 0.3)), -1.0, 1.0),
    (lambda x: x**9 - 1e-9, 0.0, 1.0),
    (lambda x: 1.5 - abs(40.0 * math.sin(3e3 * x) + 10 * x), 1e-12, 4e-4),
    # Tiny values: the extrapolation's denominator underflows to 0 (scipy's C gets inf and
    # bisects; a Coulomb level of 5e-195 N m once raised ZeroDivisionError here).
    (lambda x: 1e-170 * (x**3 - 0.2), 0.0, 1.0),
    (lambda x: 1e-300 * (math.cos(x) - x), 0.0, 1.0),
]


@pytest.mark.parametrize("xtol", [2e-12, 1e-19, 1e-6])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_same_float_as_scipy(case: int, xtol: float) -> None:
    f, a, b = CASES[case]
    assert brentq(f, a, b, xtol=xtol) == optimize.brentq(f, a, b, xtol=xtol)
    assert brentq(f, b, a, xtol=xtol) == optimize.brentq(f, b, a, xtol=xtol)


def test_random_polynomials_same_float_as_scipy() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        c = rng.normal(size=6).tolist()
        f = np.polynomial.Polynomial(c)
        a, b = -3.0, 3.0
        if f(a) * f(b) > 0:
            continue

        def g(x: float, f=f) -> float:
            return float(f(x))

        assert brentq(g, a, b, xtol=1e-15) == optimize.brentq(g, a, b, xtol=1e-15)


def test_an_interval_without_a_sign_change_is_refused() -> None:
    with pytest.raises(RootError, match="same sign"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)


def test_arsmc_general_run_is_bit_equal_with_scipys_root_finder(monkeypatch) -> None:
    """The whole Figs 14/15 closed loop (Coulomb plant, 63 events): same trace to the last bit."""
    exp = load_experiments(EXPERIMENTS / "arsmc_general.yaml")[0]
    ours = simulate(exp)
    monkeypatch.setattr(integrator, "brentq", optimize.brentq)
    theirs = simulate(exp)
    assert len(ours.events) == len(theirs.events)
    for name, column in ours.plant.items():
        assert np.array_equal(column, theirs.plant[name], equal_nan=True), name
    assert np.count_nonzero(np.diff(np.sign(ours.plant["omega"]))) > 10  # it does stick and slip
