"""Reference generator: analytic derivatives against finite differences of the values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.base import Reference
from controllers.reference import ProfileError, ReferenceGenerator

SPECS = [
    {"type": "sine", "amplitude": 1.0, "angular_frequency": 1.0},
    [
        {"type": "sine", "amplitude": 0.5, "frequency": 2.0, "phase": 0.3, "offset": 0.1},
        {"type": "ramp", "slope": -0.7, "start_time": 0.2},
    ],
    {"type": "ramp", "slope": 2.0, "start_time": 0.5, "final": 1.0},
]


def _central_difference(values: np.ndarray, h: float) -> np.ndarray:
    return (values[2:] - values[:-2]) / (2.0 * h)


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("quantity", ["theta", "omega"])
def test_derivatives_match_finite_differences(spec: object, quantity: str) -> None:
    gen = ReferenceGenerator(spec, quantity=quantity)
    h = 1e-4
    t = np.arange(0.0, 2.0, h)
    refs = [gen(float(ti)) for ti in t]
    value = np.array([r.theta if quantity == "theta" else r.omega for r in refs])
    rate = np.array([r.omega if quantity == "theta" else r.accel for r in refs])
    fd = _central_difference(value, h)
    # A ramp's corners make one central difference straddle a kink: skip the samples there.
    smooth = np.abs(np.diff(rate, n=2)) < 1e-3
    np.testing.assert_allclose(fd[smooth], rate[1:-1][smooth], atol=1e-5)
    if quantity == "theta":
        accel = np.array([r.accel for r in refs])
        fd2 = _central_difference(rate, h)
        ok = np.abs(np.diff(accel, n=2)) < 1e-3
        ok &= smooth
        np.testing.assert_allclose(fd2[ok], accel[1:-1][ok], atol=1e-4)
    else:
        assert all(math.isnan(r.theta) for r in refs)


def test_paper_reference_sin_t() -> None:
    gen = ReferenceGenerator({"type": "sine", "amplitude": 1.0, "angular_frequency": 1.0})
    r = gen(0.7)
    assert isinstance(r, Reference)
    expected = (math.sin(0.7), math.cos(0.7), -math.sin(0.7))
    assert (r.theta, r.omega, r.accel) == pytest.approx(expected)


def test_speed_step_reference() -> None:
    gen = ReferenceGenerator({"type": "step", "final": 100.0, "start_time": 0.1}, quantity="omega")
    assert gen(0.05).omega == 0.0
    assert gen(0.2).omega == 100.0 and gen(0.2).accel == 0.0


def test_invalid_quantity_and_spec() -> None:
    with pytest.raises(ValueError, match="quantity"):
        ReferenceGenerator({"type": "constant", "value": 1.0}, quantity="current")
    with pytest.raises(ProfileError, match=r"reference\.type"):
        ReferenceGenerator({"type": "chirp"})
