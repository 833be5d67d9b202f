"""ARSMC law (eqs 15, 18, 19) on the paper's Fig 14 example, projection and property tests."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.arsmc import Arsmc, ArsmcGains, projected_rate
from controllers.base import GainError, Measurement, Reference

DT = 1e-3


def friction(omega: float) -> float:
    """Friction opposing motion: 0.5 theta' + 1.5 sign(theta')."""
    return 0.5 * omega + (0.0 if omega == 0.0 else math.copysign(1.5, omega))


def simulate(
    gains: ArsmcGains,
    substeps: int,
    t_end: float = 6.0,
    inertia: float = 1.0,
    load: Callable[[float], float] = friction,
    theta0: float = 0.25,
) -> dict[str, np.ndarray]:
    """Fig 14 loop at 1 kHz, u held; the plant takes ``substeps`` RK4 steps per control period."""
    law = Arsmc(gains)
    theta, omega = theta0, 0.0
    h = DT / substeps
    rows = []
    for k in range(round(t_end / DT) + 1):
        t = k * DT
        ref = Reference(math.sin(t), math.cos(t), -math.sin(t))
        u = law.update(t, Measurement(theta, omega), ref)
        sig = law.signals
        rows.append((t, sig["e"], sig["s"], sig["J_hat"], law.inertia_estimate, u))

        def accel(w: float, u: float = u) -> float:
            return (u - load(w)) / inertia

        for _ in range(substeps):
            k1 = accel(omega)
            k2 = accel(omega + 0.5 * h * k1)
            k3 = accel(omega + 0.5 * h * k2)
            k4 = accel(omega + h * k3)
            theta += h * (omega + h * (k1 + k2 + k3) / 6.0)
            omega += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
    t, e, s, j_used, j_after, u = np.array(rows).T
    return {"t": t, "e": e, "s": s, "J_hat": j_used, "J_after": j_after, "u": u}


@pytest.mark.parametrize("substeps", [1, 10])
def test_fig14_tracks_within_1e3_after_2s_with_bounded_estimate(substeps: int) -> None:
    g = ArsmcGains(c=15.0, k_s=15.0, k=6.01, gamma=200.0, inertia_min=0.5, inertia_max=1.5)
    run = simulate(g, substeps)
    assert np.all((run["J_hat"] >= 0.5) & (run["J_hat"] <= 1.5))
    assert np.all((run["J_after"] >= 0.5) & (run["J_after"] <= 1.5))
    assert run["J_hat"].min() == 0.5  # the projection is active in this run
    assert np.abs(run["e"][run["t"] >= 2.0]).max() < 1e-3
    assert np.all(np.isfinite(run["u"]))


@pytest.mark.parametrize("j0", [0.5, 1.5])
def test_estimate_converges_to_true_inertia_without_disturbance(j0: float) -> None:
    g = ArsmcGains(inertia_estimate_initial=j0, boundary_layer="sat", boundary_width=0.01)
    run = simulate(g, substeps=1, t_end=10.0, load=lambda w: 0.0)
    assert run["J_hat"][-1] == pytest.approx(1.0, abs=0.02)


def test_update_order_u_with_current_estimate_then_advance() -> None:
    g = ArsmcGains(c=2.0, k_s=3.0, k=0.5, gamma=10.0, inertia_min=0.5, inertia_max=1.5)
    law = Arsmc(g)
    r = Reference(theta=0.0, omega=0.3, accel=1.0)
    m = Measurement(theta=0.2, omega=0.1)
    law.update(0.0, m, r)
    assert law.inertia_estimate == 1.0  # first call: dt = 0, no adaptation
    u = law.update(0.01, m, r)
    e, e_dot = 0.2, 0.1 - 0.3
    s = 2.0 * e + e_dot
    w = 1.0 - 2.0 * e_dot  # theta_d'' - c e' (e', not theta')
    sig = law.signals
    assert sig["J_hat"] == 1.0
    assert sig["u_a"] == pytest.approx(1.0 * w)
    assert sig["u_s1"] == pytest.approx(-3.0 * s)
    assert s > 0.1 and sig["u_s2"] == -0.5
    assert u == pytest.approx(sig["u_a"] + sig["u_s1"] + sig["u_s2"])
    assert sig["J_hat_dot"] == pytest.approx(-10.0 * s * w)
    assert law.inertia_estimate == pytest.approx(1.0 + 0.01 * sig["J_hat_dot"])


def test_estimate_uses_e_dot_not_theta_dot() -> None:
    law = Arsmc(ArsmcGains(c=5.0, k_s=0.0, k=0.0))
    law.update(0.0, Measurement(theta=0.0, omega=2.0), Reference(theta=0.0, omega=2.0, accel=0.4))
    assert law.signals["u_a"] == pytest.approx(1.0 * 0.4)  # e' = 0: theta' = 2 does not enter


def test_projection_freezes_only_outward_rates() -> None:
    assert projected_rate(1.0, 1.5, 0.5, 1.5) == 0.0
    assert projected_rate(-1.0, 1.5, 0.5, 1.5) == -1.0
    assert projected_rate(-1.0, 0.5, 0.5, 1.5) == 0.0
    assert projected_rate(1.0, 0.5, 0.5, 1.5) == 1.0
    assert projected_rate(3.0, 1.0, 0.5, 1.5) == 3.0


def test_large_step_is_clipped_to_bound() -> None:
    law = Arsmc(ArsmcGains(gamma=1e6))
    r = Reference(0.0, 0.0, 5.0)
    law.update(0.0, Measurement(1.0, 0.0), r)
    law.update(0.1, Measurement(1.0, 0.0), r)  # rate = -gamma s w < 0, huge
    assert law.inertia_estimate == 0.5


finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
step = st.tuples(st.floats(min_value=0.0, max_value=0.2), finite, finite, finite, finite, finite)
gain_sets = st.builds(
    lambda c, ks, k, gamma, lo, width, frac, layer: ArsmcGains(
        c=c,
        k_s=ks,
        k=k,
        gamma=gamma,
        inertia_min=lo,
        inertia_max=lo + width,
        inertia_estimate_initial=lo + frac * width,
        boundary_layer=layer,
        boundary_width=0.1,
    ),
    st.floats(1e-3, 1e3),
    st.floats(0.0, 1e3),
    st.floats(0.0, 1e2),
    st.floats(0.0, 1e6),
    st.floats(1e-3, 10.0),
    st.floats(0.0, 10.0),
    st.floats(0.0, 1.0),
    st.sampled_from(["sign", "sat", "tanh"]),
)


@settings(max_examples=200, deadline=None)
@given(gains=gain_sets, steps=st.lists(step, min_size=1, max_size=40))
def test_property_finite_output_and_estimate_in_bounds(gains: ArsmcGains, steps: list) -> None:
    law = Arsmc(gains)
    t = 0.0
    for dt, theta, omega, theta_d, omega_d, accel in steps:
        t += dt
        u = law.update(t, Measurement(theta, omega), Reference(theta_d, omega_d, accel))
        assert math.isfinite(u)
        assert gains.inertia_min <= law.inertia_estimate <= gains.inertia_max
        assert gains.inertia_min <= law.signals["J_hat"] <= gains.inertia_max


@settings(max_examples=100, deadline=None)
@given(
    values=st.lists(
        st.tuples(finite, st.floats(allow_nan=True, allow_infinity=True)), min_size=1, max_size=20
    )
)
def test_property_non_finite_inputs_never_move_the_estimate(values: list) -> None:
    law = Arsmc(ArsmcGains(gamma=1e4))
    t = 0.0
    for theta, maybe_bad in values:
        t += 1e-3
        before = law.inertia_estimate
        u = law.update(t, Measurement(theta, maybe_bad), Reference(0.0, 0.0, 1.0))
        if not math.isfinite(maybe_bad):
            assert math.isnan(u) and law.inertia_estimate == before
        assert 0.5 <= law.inertia_estimate <= 1.5


@pytest.mark.parametrize(
    ("changes", "names"),
    [
        ({"inertia_estimate_initial": 0.0}, ["inertia_estimate_initial", "0.0", "[0.5, 1.5]"]),
        ({"inertia_estimate_initial": 2.0}, ["inertia_estimate_initial"]),
        ({"inertia_min": 2.0}, ["inertia_min", "inertia_max", "<="]),
        ({"inertia_min": 0.0}, ["inertia_min", "> 0"]),
        ({"gamma": -1.0}, ["gamma"]),
        ({"c": -15.0}, ["c"]),
        ({"k_s": math.inf}, ["k_s", "inf"]),
        ({"boundary_layer": "sgn"}, ["boundary_layer"]),
        ({"u_min": 1.0, "u_max": -1.0}, ["u_min", "u_max"]),
    ],
)
def test_invalid_gains(changes: dict, names: list[str]) -> None:
    with pytest.raises(GainError) as info:
        ArsmcGains(**changes).validate()
    for name in names:
        assert name in str(info.value)
    law = Arsmc(ArsmcGains())
    with pytest.raises(GainError):
        law.set_gains(ArsmcGains(**changes))
    assert law.gains == ArsmcGains()


def test_initial_estimate_default_and_reset() -> None:
    assert ArsmcGains(inertia_min=0.01, inertia_max=0.03).initial_estimate == pytest.approx(0.02)
    law = Arsmc(ArsmcGains(inertia_estimate_initial=0.7))
    for k in range(50):
        law.update(k * DT, Measurement(0.3, 0.0), Reference(0.0, 0.0, 1.0))
    assert law.inertia_estimate != 0.7
    law.reset()
    assert law.inertia_estimate == 0.7
    law.set_gains(ArsmcGains(inertia_min=0.8, inertia_max=0.9, inertia_estimate_initial=0.85))
    assert law.inertia_estimate == 0.8  # kept, clipped into the new bounds
