"""SMC law (eqs 4-9) on the paper's Fig 13 example: reaching, sliding band, boundary layers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.base import GainError, Measurement, Reference
from controllers.smc import Smc, SmcGains, switching

DT = 1e-3
NAN = float("nan")


def friction(omega: float) -> float:
    """Friction force opposing motion: 0.5 theta' + 1.5 sign(theta')."""
    return 0.5 * omega + (0.0 if omega == 0.0 else math.copysign(1.5, omega))


def simulate(gains: SmcGains, t_end: float = 10.0, inertia: float = 10.0) -> dict[str, np.ndarray]:
    """Fig 13 loop ``J theta'' = u - friction``: explicit Euler at 1 ms, u and sign held a step."""
    smc = Smc(gains)
    theta, omega = 0.3, 1.0
    rows = []
    for k in range(round(t_end / DT) + 1):
        t = k * DT
        ref = Reference(math.sin(t), math.cos(t), -math.sin(t))
        u = smc.update(t, Measurement(theta, omega), ref)
        sig = smc.signals
        rows.append((t, sig["e"], sig["s"], u))
        accel = (u - friction(omega)) / inertia
        theta, omega = theta + DT * omega, omega + DT * accel
    t, e, s, u = np.array(rows).T
    return {"t": t, "e": e, "s": s, "u": u}


def test_fig13_reaches_and_stays_in_sliding_band() -> None:
    run = simulate(SmcGains(c=0.5, k=0.5, inertia=10.0))
    t, s, e = run["t"], run["s"], run["e"]
    assert s[0] == pytest.approx(0.5 * 0.3)
    # |s'| >= k - max|friction|/J ~ 0.25: the surface is reached well within 1 s.
    band = 3.0 * DT * (0.5 + 0.3)
    reached = t[np.argmax(np.abs(s) < band)]
    assert reached < 0.6
    assert np.abs(s[t >= reached]).max() < band
    # On the surface e' = -c e: the error decays like exp(-c t).
    ratio = e[t == 8.0][0] / e[t == 4.0][0]
    assert ratio == pytest.approx(math.exp(-0.5 * 4.0), rel=0.05)


def test_too_small_switching_gain_cannot_hold_the_surface() -> None:
    run = simulate(SmcGains(c=0.5, k=0.05, inertia=10.0))
    assert np.abs(run["s"][run["t"] > 2.0]).max() > 0.1


@pytest.mark.parametrize("layer", ["sat", "tanh"])
def test_boundary_layer_bounds_s_by_phi_and_removes_chattering(layer: str) -> None:
    phi = 0.05
    smooth = simulate(SmcGains(boundary_layer=layer, boundary_width=phi))
    t, s = smooth["t"], smooth["s"]
    inside = t[np.argmax(np.abs(s) <= phi)]
    assert inside < 0.6
    assert np.abs(s[t >= inside]).max() <= phi
    # Inside the layer |s| settles near phi * |friction|/(J k) < phi/2.
    assert np.abs(s[t >= 2.0]).max() < 0.5 * phi
    chatter = simulate(SmcGains(boundary_layer="sign"))
    late = t >= 2.0
    variation_sign = np.abs(np.diff(chatter["u"][late])).sum()
    variation_smooth = np.abs(np.diff(smooth["u"][late])).sum()
    assert variation_smooth < 0.05 * variation_sign


def test_control_law_is_eq9() -> None:
    g = SmcGains(c=2.0, k=0.7, inertia=3.0)
    smc = Smc(g)
    m, r = Measurement(theta=0.4, omega=-0.1), Reference(theta=0.1, omega=0.5, accel=1.2)
    u = smc.update(0.0, m, r)
    e, e_dot = 0.3, -0.6
    s = 2.0 * e + e_dot
    assert smc.signals["s"] == pytest.approx(s)
    assert u == pytest.approx(3.0 * (-2.0 * e_dot + 1.2 - 0.7 * math.copysign(1.0, s)))
    assert smc.signals == pytest.approx({"e": e, "e_dot": e_dot, "s": s, "u_unsat": u, "u": u})


def test_output_clamp() -> None:
    smc = Smc(SmcGains(u_min=-1.0, u_max=2.0))
    u = smc.update(0.0, Measurement(theta=-5.0, omega=0.0), Reference(0.0, 0.0, 0.0))
    assert u == 2.0 and smc.signals["u_unsat"] > 2.0


def test_switching_functions() -> None:
    assert switching(0.0, "sign", 0.1) == 0.0
    assert switching(-3.0, "sign", 0.1) == -1.0
    assert switching(0.05, "sat", 0.1) == pytest.approx(0.5)
    assert switching(0.5, "sat", 0.1) == 1.0
    assert switching(0.1, "tanh", 0.1) == pytest.approx(math.tanh(1.0))
    with pytest.raises(ValueError, match="boundary_layer"):
        switching(1.0, "relay", 0.1)


def test_non_finite_input_and_time_rules() -> None:
    smc = Smc(SmcGains())
    r = Reference(0.0, 1.0, 0.0)
    u0 = smc.update(0.0, Measurement(0.1, 0.2), r)
    assert smc.update(0.0, Measurement(5.0, 5.0), r) == u0  # dt == 0 holds
    assert math.isnan(smc.update(0.1, Measurement(NAN, 0.2), r))
    assert math.isnan(smc.update(0.1, Measurement(0.1, 0.2), Reference(NAN, 1.0, 0.0)))
    with pytest.raises(ValueError):
        smc.update(-1.0, Measurement(0.1, 0.2), r)


@pytest.mark.parametrize(
    ("changes", "names"),
    [
        ({"c": 0.0}, ["c", "> 0"]),
        ({"k": -0.5}, ["k", ">= 0"]),
        ({"inertia": -10.0}, ["inertia"]),
        ({"boundary_layer": "relay"}, ["boundary_layer", "'relay'"]),
        ({"boundary_width": 0.0}, ["boundary_width"]),
        ({"u_min": 3.0, "u_max": 3.0}, ["u_min", "u_max"]),
        ({"c": math.nan}, ["c", "nan"]),
    ],
)
def test_invalid_gains(changes: dict, names: list[str]) -> None:
    with pytest.raises(GainError) as info:
        SmcGains(**changes).validate()
    for name in names:
        assert name in str(info.value)
    smc = Smc(SmcGains())
    with pytest.raises(GainError):
        smc.set_gains(SmcGains(**changes))
    assert smc.gains == SmcGains()
