"""PID law: derivative filter against its transfer function, anti-windup, kick, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from controllers.base import GainError, Measurement, Reference
from controllers.pid import Pid, PidGains

NAN = float("nan")


def _derivative_only(tau: float, kd: float = 0.5) -> Pid:
    return Pid(PidGains(kp=0.0, ki=0.0, kd=kd, derivative_time_constant=tau, feedback="theta"))


def _drive(pid: Pid, times: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Outputs for a position loop whose error is ``errors`` (measurement held at 0)."""
    pairs = zip(times, errors, strict=True)
    return np.array([pid.update(t, Measurement(theta=0.0), Reference(theta=e)) for t, e in pairs])


@pytest.mark.parametrize("tau", [1e-3, 1e-2])
def test_derivative_filter_matches_kd_s_over_tau_s_plus_1(tau: float) -> None:
    kd = 0.5
    t = np.arange(0.0, 0.3, 1e-3)
    e = np.sin(2 * np.pi * 20.0 * t) + 3.0 * t
    u = _drive(_derivative_only(tau, kd), t, e)
    # lsim interpolates the input linearly between samples: the hold the filter is exact for.
    _, y_lsim, _ = signal.lsim(([kd, 0.0], [tau, 1.0]), e, t)
    np.testing.assert_allclose(u, y_lsim, rtol=1e-7, atol=1e-9)
    num, den, _ = signal.cont2discrete(([kd, 0.0], [tau, 1.0]), 1e-3, method="foh")
    _, y_d = signal.dlsim((np.ravel(num), np.ravel(den), 1e-3), e)
    np.testing.assert_allclose(u, np.ravel(y_d), rtol=1e-7, atol=1e-9)


def test_derivative_filter_uses_measured_dt_ramp_response() -> None:
    tau, kd, slope = 2e-3, 0.3, 4.0
    rng = np.random.default_rng(1)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(1e-4, 2e-3, 200))])
    u = _drive(_derivative_only(tau, kd), t, slope * t)
    np.testing.assert_allclose(u, kd * slope * (1.0 - np.exp(-t / tau)), rtol=1e-9, atol=1e-12)


def test_zero_time_constant_is_backward_difference() -> None:
    t = np.arange(0.0, 0.05, 1e-3)
    e = np.cos(40.0 * t)
    u = _drive(_derivative_only(0.0, kd=1.0), t, e)
    np.testing.assert_allclose(u[1:], np.diff(e) / 1e-3, rtol=1e-9)
    assert u[0] == 0.0


def test_steady_state_sine_amplitude_and_phase() -> None:
    tau, kd, w = 1e-3, 0.01, 2 * np.pi * 50.0
    dt = 1e-5
    t = np.arange(0.0, 0.1, dt)
    u = _drive(_derivative_only(tau, kd), t, np.sin(w * t))
    gain = kd * w / math.hypot(1.0, w * tau)
    phase = math.pi / 2 - math.atan(w * tau)
    late = t > 0.05
    np.testing.assert_allclose(u[late], gain * np.sin(w * t[late] + phase), atol=2e-3 * gain)


@pytest.mark.parametrize(("source", "kicks"), [("error", True), ("measurement", False)])
def test_reference_step_kick_only_with_derivative_on_error(source: str, kicks: bool) -> None:
    pid = Pid(PidGains(kp=1.0, ki=0.0, kd=0.1, derivative_on=source, feedback="omega"))
    d_terms = []
    for k in range(200):
        t = k * 1e-3
        pid.update(t, Measurement(omega=0.2), Reference(omega=1.0 if t >= 0.1 else 0.0))
        d_terms.append(pid.signals["d"])
    peak = max(abs(d) for d in d_terms)
    if kicks:
        assert peak == pytest.approx(0.1 * (1.0 - math.exp(-1.0)) / 1e-3, rel=1e-9)
    else:
        assert peak == 0.0


def test_derivative_on_measurement_equals_error_form_for_constant_reference() -> None:
    gains = {"kp": 0.5, "ki": 0.0, "kd": 0.05, "feedback": "omega"}
    on_error = Pid(PidGains(derivative_on="error", **gains))
    on_meas = Pid(PidGains(derivative_on="measurement", **gains))
    for k in range(100):
        t = k * 1e-3
        m, r = Measurement(omega=math.sin(30 * t)), Reference(omega=0.7)
        assert on_error.update(t, m, r) == pytest.approx(on_meas.update(t, m, r), abs=1e-12)


def _first_order_loop(mode: str, reference, t_end: float = 10.0, dt: float = 1e-3):
    """PI on ``0.5 y' = -y + u`` with ``|u| <= 1.2``; returns times, outputs, commands, i-terms."""
    pid = Pid(
        PidGains(kp=2.0, ki=4.0, kd=0.0, u_min=-1.2, u_max=1.2, antiwindup=mode, feedback="omega")
    )
    a = math.exp(-dt / 0.5)
    y = 0.0
    rows = []
    for k in range(round(t_end / dt) + 1):
        t = k * dt
        u = pid.update(t, Measurement(omega=y), Reference(omega=reference(t)))
        rows.append((t, y, u, pid.signals["i"]))
        y = a * y + (1.0 - a) * u  # exact ZOH step of the plant
    return np.array(rows).T


def _settling_time(t: np.ndarray, y: np.ndarray, target: float, after: float = 0.0) -> float:
    outside = (np.abs(y - target) > 0.02 * abs(target)) & (t >= after)
    return float(t[outside].max()) if outside.any() else after


def test_antiwindup_step_into_saturation() -> None:
    results = {
        m: _first_order_loop(m, lambda t: 1.0) for m in ("none", "back_calculation", "conditional")
    }
    t, y_none, _, i_none = results["none"]
    assert y_none.max() - 1.0 > 0.05  # windup overshoot
    assert i_none.max() > 1.2  # the integral alone exceeds the output limit
    for mode in ("back_calculation", "conditional"):
        _, y, u, i = results[mode]
        assert y.max() - 1.0 < 1e-3
        assert i.max() <= 1.2 + 1e-9
        assert _settling_time(t, y, 1.0) < _settling_time(t, y_none, 1.0) - 0.3
        assert np.all(np.abs(u) <= 1.2)


def test_antiwindup_recovery_after_long_saturation() -> None:
    def reference(t: float) -> float:
        return 2.0 if t < 5.0 else 0.5  # 2.0 is out of reach (y <= 1.2) for 5 s

    t, y_none, u_none, i_none = _first_order_loop("none", reference, t_end=15.0)
    assert i_none[t < 5.0].max() > 10.0  # wound up far beyond the limit
    settle_none = _settling_time(t, y_none, 0.5, after=5.0)
    for mode in ("back_calculation", "conditional"):
        _, y, u, _ = _first_order_loop(mode, reference, t_end=15.0)
        leave = t[(t >= 5.0) & (u < 1.2)].min()
        leave_none = t[(t >= 5.0) & (u_none < 1.2)].min()
        assert leave - 5.0 < 0.01
        assert leave_none - 5.0 > 1.0
        assert _settling_time(t, y, 0.5, after=5.0) < settle_none - 1.0


def test_integrator_clamp() -> None:
    pid = Pid(
        PidGains(
            kp=0.0, ki=10.0, kd=0.0, i_min=-0.3, i_max=0.4, antiwindup="none", feedback="omega"
        )
    )
    values = []
    for k in range(300):
        pid.update(k * 1e-2, Measurement(omega=0.0), Reference(omega=1.0 if k < 150 else -1.0))
        values.append(pid.integral)
    assert max(values) == pytest.approx(0.4) and min(values) == pytest.approx(-0.3)


def test_default_tracking_time_constant() -> None:
    g = PidGains(kp=1.0, ki=4.0, kd=0.01)
    assert g.effective_tracking_time_constant == pytest.approx(math.sqrt(0.25 * 0.01))
    assert PidGains(kp=1.0, ki=4.0, kd=0.0).effective_tracking_time_constant == pytest.approx(0.25)
    assert PidGains(tracking_time_constant=0.2).effective_tracking_time_constant == 0.2


@pytest.mark.parametrize(
    ("feedback", "measurement", "expected_e"),
    [
        ("tach_voltage", Measurement(theta=9.0, omega=9.0, tach_voltage=0.4), 2.0 * 0.5 - 0.4),
        ("omega", Measurement(theta=9.0, omega=1.5, tach_voltage=9.0), 2.0 - 1.5),
        ("theta", Measurement(theta=0.25, omega=9.0, tach_voltage=9.0), 1.0 - 0.25),
    ],
)
def test_feedback_selection(feedback: str, measurement: Measurement, expected_e: float) -> None:
    pid = Pid(PidGains(kp=3.0, ki=0.0, kd=0.0, feedback=feedback, tach_constant=0.5))
    u = pid.update(0.0, measurement, Reference(theta=1.0, omega=2.0, accel=0.0))
    assert pid.signals["e"] == pytest.approx(expected_e)
    assert u == pytest.approx(3.0 * expected_e)


def test_speed_loop_ignores_missing_angle() -> None:
    pid = Pid(PidGains(feedback="omega"))
    assert math.isfinite(pid.update(0.0, Measurement(omega=1.0), Reference(omega=2.0)))


def test_first_call_has_no_integral_or_derivative_and_dt_zero_holds() -> None:
    pid = Pid(PidGains(kp=1.0, ki=5.0, kd=0.1, feedback="omega"))
    u0 = pid.update(1.0, Measurement(omega=0.0), Reference(omega=1.0))
    assert u0 == pytest.approx(1.0)
    assert pid.signals["i"] == 0.0 and pid.signals["d"] == 0.0
    u1 = pid.update(1.01, Measurement(omega=0.5), Reference(omega=1.0))
    held_signals = pid.signals
    held_integral = pid.integral
    assert pid.update(1.01, Measurement(omega=-7.0), Reference(omega=3.0)) == u1
    assert pid.signals == held_signals
    assert pid.integral == held_integral


@pytest.mark.parametrize("tau", [1e-3, 1e-2])
def test_filter_started_at_rest_gives_the_continuous_kick(tau: float) -> None:
    """A constant error e0 from t = 0: through kd s/(T s + 1) started from rest (its input
    jumping from 0 to e0) the derivative term is kd e0/T exp(-t/T) at every sample; started
    charged (the default, the block PID) it is 0 throughout."""
    kd, e0 = 0.5, 2.0
    t = np.arange(0.0, 0.02, 1e-4)
    errors = np.full_like(t, e0)
    rest = Pid(
        PidGains(
            kp=0.0,
            kd=kd,
            derivative_time_constant=tau,
            derivative_filter_start="rest",
            feedback="theta",
        )
    )
    np.testing.assert_allclose(_drive(rest, t, errors), kd * e0 / tau * np.exp(-t / tau), rtol=1e-9)
    assert np.all(_drive(_derivative_only(tau, kd), t, errors) == 0.0)


def test_negative_dt_and_bad_time_raise() -> None:
    pid = Pid(PidGains(feedback="omega"))
    pid.update(1.0, Measurement(omega=0.0), Reference(omega=1.0))
    with pytest.raises(ValueError, match="before"):
        pid.update(0.5, Measurement(omega=0.0), Reference(omega=1.0))
    with pytest.raises(ValueError, match="finite"):
        pid.update(NAN, Measurement(omega=0.0), Reference(omega=1.0))


def test_non_finite_input_returns_nan_and_leaves_state_alone() -> None:
    gains = PidGains(
        kp=1.0, ki=3.0, kd=0.05, u_min=-2.0, u_max=2.0, feedback="tach_voltage", tach_constant=0.8
    )
    clean, poisoned = Pid(gains), Pid(gains)
    bad = {50: (NAN, 1.0), 51: (0.1, math.inf), 120: (-math.inf, 1.0)}
    for k in range(200):
        t = k * 1e-3
        if k in bad:
            tach, omega_d = bad[k]
            out = poisoned.update(t, Measurement(tach_voltage=tach), Reference(omega=omega_d))
            assert math.isnan(out)
            assert all(math.isnan(v) for v in poisoned.signals.values())
            continue
        m = Measurement(tach_voltage=0.5 * math.sin(20 * t))
        r = Reference(omega=1.0 + (t > 0.1))
        assert poisoned.update(t, m, r) == clean.update(t, m, r)
        assert poisoned.signals == clean.signals


@pytest.mark.parametrize(
    ("changes", "names"),
    [
        ({"kp": -1.0}, ["kp", "-1.0"]),
        ({"ki": NAN}, ["ki", "nan"]),
        ({"kd": math.inf}, ["kd", "inf"]),
        ({"derivative_time_constant": -1e-3}, ["derivative_time_constant"]),
        ({"u_min": 1.0, "u_max": 0.0}, ["u_min", "u_max", "<"]),
        ({"u_min": NAN}, ["u_min"]),
        ({"i_min": 2.0, "i_max": 2.0}, ["i_min", "i_max"]),
        ({"antiwindup": "clamp"}, ["antiwindup", "'clamp'", "back_calculation"]),
        ({"derivative_on": "setpoint"}, ["derivative_on"]),
        ({"feedback": "current"}, ["feedback", "tach_voltage"]),
        ({"tach_constant": 0.0}, ["tach_constant", "> 0"]),
        ({"tracking_time_constant": 0.0}, ["tracking_time_constant"]),
        ({"kp": 0.0, "ki": 1.0}, ["tracking_time_constant"]),
        ({"kp": "1.0"}, ["kp", "real number"]),
        ({"derivative_filter_start": "warm"}, ["derivative_filter_start", "charged", "rest"]),
        (
            {"derivative_filter_start": "rest", "derivative_time_constant": 0.0},
            ["derivative_filter_start", "derivative_time_constant > 0"],
        ),
    ],
)
def test_invalid_gains_are_rejected_and_old_gains_kept(changes: dict, names: list[str]) -> None:
    bad = PidGains(**changes)
    with pytest.raises(GainError) as info:
        bad.validate()
    for name in names:
        assert name in str(info.value)
    with pytest.raises(GainError):
        Pid(bad)
    good = PidGains(kp=2.0, feedback="omega")
    pid = Pid(good)
    with pytest.raises(GainError):
        pid.set_gains(bad)
    assert pid.gains is good
    assert pid.update(0.0, Measurement(omega=0.0), Reference(omega=1.0)) == pytest.approx(2.0)


def test_gain_error_is_value_error_and_from_mapping() -> None:
    assert issubclass(GainError, ValueError)
    g = PidGains.from_mapping({"kp": 1.0, "ki": 2.0, "feedback": "omega"})
    assert g.ki == 2.0
    with pytest.raises(GainError, match="kq"):
        PidGains.from_mapping({"kq": 1.0})
    with pytest.raises(GainError, match="PidGains"):
        Pid(PidGains()).set_gains(object())  # type: ignore[arg-type]


def test_set_gains_keeps_integral_bumpless() -> None:
    pid = Pid(PidGains(kp=1.0, ki=2.0, kd=0.0, feedback="omega"))
    for k in range(100):
        pid.update(k * 1e-2, Measurement(omega=0.0), Reference(omega=1.0))
    before = pid.integral
    pid.set_gains(PidGains(kp=1.0, ki=8.0, kd=0.0, feedback="omega"))
    assert pid.integral == before
    pid.set_gains(PidGains(kp=1.0, ki=8.0, kd=0.0, feedback="omega", i_max=0.5))
    assert pid.integral == 0.5


def test_reset_forgets_state() -> None:
    pid = Pid(PidGains(kp=1.0, ki=2.0, kd=0.1, feedback="omega"))
    for k in range(10):
        pid.update(k * 1e-2, Measurement(omega=0.0), Reference(omega=1.0))
    pid.reset()
    assert pid.integral == 0.0
    assert math.isnan(pid.last_command)
    assert pid.update(0.0, Measurement(omega=0.0), Reference(omega=1.0)) == pytest.approx(1.0)
    assert set(pid.signals) == set(Pid.SIGNALS)


def test_a_tiny_kd_gives_a_positive_tracking_time_constant():
    """Ti Td underflows to 0 for kd = 5e-324 (hypothesis found it): Tt stays sqrt(Ti) sqrt(Td)
    and the back-calculation steps without dividing by zero."""
    g = PidGains(kp=1.0, ki=2.0, kd=5e-324, antiwindup="back_calculation", u_max=1.0, u_min=-1.0)
    assert g.effective_tracking_time_constant == math.sqrt(0.5) * math.sqrt(5e-324) > 0.0
    pid = Pid(g)
    for k in range(3):
        u = pid.update(0.0625 * k, Measurement(0.0, 0.0, 0.0), Reference(1.0, 1.0, 0.0))
        assert math.isfinite(u)


def test_a_subnormal_kp_tracks_the_whole_excess_at_once():
    """kp = 5e-324 with kd = 0 makes Ti = kp/ki underflow to 0 (hypothesis found it beside a CPU
    hog): Tt = 0 is the limit of the back-calculation, i' = excess/Tt, so the whole last excess
    goes into the integral at once instead of dividing by zero."""
    g = PidGains(kp=5e-324, ki=2.0, kd=0.0, antiwindup="back_calculation", u_min=0.0, u_max=1.0)
    assert g.effective_tracking_time_constant == 0.0
    pid = Pid(g)
    i_before, excess = 0.0, 0.0
    for k in range(4):
        u = pid.update(0.0625 * k, Measurement(0.0, 0.0, 0.0), Reference(0.0, 10.0, 0.0))
        if k:  # the integral's candidate plus all of the previous excess, then clamped
            candidate = i_before + 2.0 * 0.0625 * 10.0
            assert pid.signals["i"] == min(max(candidate + excess, g.i_min), g.i_max)
        i_before, excess = pid.signals["i"], u - pid.signals["u_unsat"]
        assert 0.0 <= u <= 1.0


def test_a_subnormal_kp_with_kd_gives_sqrt_kd_over_ki():
    """With kd > 0 a subnormal kp makes Ti 0 and Td inf, whose product is NaN: Tt is then
    sqrt(Ti Td) = sqrt(kd/ki) computed directly, and the loop stays finite."""
    g = PidGains(kp=5e-324, ki=2.0, kd=0.5, antiwindup="back_calculation", u_min=0.0, u_max=1.0)
    assert g.effective_tracking_time_constant == math.sqrt(0.25)
    pid = Pid(g)
    for k in range(4):
        u = pid.update(0.0625 * k, Measurement(0.0, 0.0, 0.0), Reference(0.0, 10.0, 0.0))
        assert 0.0 <= u <= 1.0 and math.isfinite(pid.signals["i"])
