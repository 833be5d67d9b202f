"""Load-step recovery metrics against loops whose recovery is known in closed form, and a PI
loop simulated by scipy whose lost angle is known from its integrator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from servo_sim.analysis.recovery import angle_deviation, recovery

DT = 1e-4


def _first_order(a: float, tau: float, t0: float, end: float) -> tuple[np.ndarray, np.ndarray]:
    """A first-order loop's error after a step at t0: a exp(-(t - t0)/tau), 0 before."""
    t = np.arange(0.0, end + DT / 2, DT)
    return t, np.where(t >= t0, a * np.exp(-(t - t0) / tau), 0.0)


@pytest.mark.parametrize("a, tau, band", [(0.5, 0.02, 0.01), (-2.0, 0.1, 0.05), (1.0, 0.005, 0.2)])
def test_first_order_recovery_is_tau_log_of_peak_over_band(a, tau, band) -> None:
    t0, end, window = 0.3, 1.5, 0.1
    t, e = _first_order(a, tau, t0, end)
    r = recovery(t, e, t0, band, window)
    assert r.peak == pytest.approx(abs(a), rel=1e-12) and r.peak_time == pytest.approx(0.0)
    # |e| <= band from t0 + tau ln(|a|/band) on: the first sample at or after it
    exact = tau * math.log(abs(a) / band)
    assert exact - 1e-12 <= r.recovery_time < exact + DT + 1e-12
    assert r.before_max_abs == 0.0
    # mean over the last window, analytically: a tau/W (e^{-(T-W-t0)/tau} - e^{-(T-t0)/tau})
    start, end_ = (t[-1] - window - t0) / tau, (t[-1] - t0) / tau
    mean = a * tau / window * (math.exp(-start) - math.exp(-end_))
    assert r.final_mean == pytest.approx(mean, rel=1e-3, abs=1e-15)
    assert r.final_max_abs == pytest.approx(abs(a) * math.exp(-start), rel=1e-2)


def test_critically_damped_peak_time_and_height() -> None:
    """e = a (s/tau) exp(1 - s/tau), s = t - t0: peak a at s = tau, back under b at the larger
    root of (s/tau) exp(1 - s/tau) = b/a."""
    from scipy.optimize import brentq

    a, tau, t0, band = 0.4, 0.015, 0.2, 0.02
    t = np.arange(0.0, 0.8, DT)
    s = np.clip(t - t0, 0.0, None)
    e = a * (s / tau) * np.exp(1.0 - s / tau)
    r = recovery(t, e, t0, band, 0.05)
    assert r.peak == pytest.approx(a, rel=1e-6)
    assert r.peak_time == pytest.approx(tau, abs=DT)
    root = brentq(lambda x: (x / tau) * math.exp(1 - x / tau) - band / a, tau, 100 * tau)
    assert root - 1e-12 <= r.recovery_time < root + DT + 1e-12


def test_not_recovered_never_left_and_bad_input() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    offset = np.where(t >= 0.5, 0.1, 0.0)  # a constant offset after the step
    r = recovery(t, offset, 0.5, 0.05, 0.1)
    assert r.recovery_time is None and r.final_mean == pytest.approx(0.1)
    small = recovery(t, offset, 0.5, 0.2, 0.1)
    assert small.recovery_time == 0.0  # the step never took it out of the band
    nan = offset.copy()
    nan[700] = math.nan  # a missing sample is skipped, not read as 0
    assert recovery(t, nan, 0.5, 0.05, 0.1).final_mean == pytest.approx(0.1)
    for args in ((1.5, 0.05, 0.1), (0.5, 0.0, 0.1), (0.5, 0.05, 0.0), (0.0, 0.05, 0.1)):
        with pytest.raises(ValueError):
            recovery(t, offset, *args)
    with pytest.raises(ValueError):
        recovery(t[::-1], offset, 0.5, 0.05, 0.1)


def test_angle_deviation_of_a_pi_loop_is_the_integrators_share_of_the_load() -> None:
    """Plant tau w' = -w + K (u - d), PI u = kp e + ki int e, e = r - w: after a load step d0
    the integrator must supply d0, so int e over the recovery is d0/ki exactly. scipy
    simulates the loop; the integral of its speed error is compared with that."""
    tau, gain, kp, ki, d0, t0 = 0.05, 2.0, 1.5, 40.0, 0.7, 0.1
    # states (w, z = int e), input d; with r = 0: e = -w
    a = np.array([[(-1.0 - gain * kp) / tau, gain * ki / tau], [-1.0, 0.0]])
    b = np.array([[-gain / tau], [0.0]])
    c = np.array([[1.0, 0.0]])
    t = np.arange(0.0, 1.5, DT)
    d = np.where(t >= t0, d0, 0.0)
    _, w, _ = signal.lsim((a, b, c, np.zeros((1, 1))), d, t)
    error = -w  # reference 0 minus output
    lost = angle_deviation(t, error, t0)
    assert np.all(lost[t < t0] == 0.0)
    assert lost[-1] == pytest.approx(d0 / ki, rel=1e-4)
    # the running integral against an independent trapezoid on each prefix
    k = np.searchsorted(t, 0.4)
    keep = t >= t0
    assert lost[k] == pytest.approx(np.trapezoid(error[keep & (t <= t[k])], t[keep & (t <= t[k])]))
    r = recovery(t, error, t0, 0.02, 0.1)
    assert r.peak > 0.02 and r.recovery_time is not None and abs(r.final_mean) < 1e-6
