"""The array forms of the PID and ARSMC laws (controllers.vectorised) give, set by set, the
numbers of the scalar laws they are copied from, for every option, with saturation,
anti-windup, projection and non-finite inputs exercised."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.arsmc import Arsmc, ArsmcGains
from controllers.base import GainError, Measurement, Reference
from controllers.pid import Pid, PidGains
from controllers.vectorised import ArsmcArrays, PidArrays

STEPS = 400
PERIOD = 1e-3


def _inputs(seed: int, n_sets: int) -> dict[str, np.ndarray]:
    """Measurements and references per step and set; one set sees NaN for a few steps."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS) * PERIOD
    data = {
        "theta": np.sin(3.0 * t)[:, None] + 0.3 * rng.standard_normal((STEPS, n_sets)),
        "omega": 3.0 * np.cos(3.0 * t)[:, None] + rng.standard_normal((STEPS, n_sets)),
        "tach": 0.5 * rng.standard_normal((STEPS, n_sets)),
        "ref": np.stack([np.sin(2.0 * t), 2.0 * np.cos(2.0 * t), -4.0 * np.sin(2.0 * t)], 1),
    }
    data["theta"][100:103, 1] = np.nan
    data["omega"][200, 1] = np.nan
    return data


def _run_arrays(law, data, n_sets):
    """Drive the array law as servo_sim.sim.batch does: dt 0 until a set's first update."""
    t_prev, started = np.zeros(n_sets), np.zeros(n_sets, dtype=bool)
    out = {name: np.empty((STEPS, n_sets)) for name in law.SIGNALS}
    for k in range(STEPS):
        t = k * PERIOD
        theta, omega, tach = data["theta"][k], data["omega"][k], data["tach"][k]
        ref = tuple(data["ref"][k])
        ok = np.logical_and.reduce([np.isfinite(a) for a in law.required(theta, omega, tach, ref)])
        dt = np.where(started, t - t_prev, 0.0)
        values = law.step(dt, ok, theta, omega, tach, ref)
        for name in law.SIGNALS:
            out[name][k] = np.where(ok, values[name], np.nan)
        t_prev = np.where(ok, t, t_prev)
        started |= ok
    return out


def _run_scalar(laws, data):
    out = {name: np.empty((STEPS, len(laws))) for name in laws[0].SIGNALS}
    for k in range(STEPS):
        ref = Reference(*data["ref"][k])
        for i, law in enumerate(laws):
            m = Measurement(data["theta"][k, i], data["omega"][k, i], data["tach"][k, i])
            law.update(k * PERIOD, m, ref)
            for name, value in law.signals.items():
                out[name][k, i] = value
    return out


def _assert_same(scalar, arrays):
    assert sorted(scalar) == sorted(arrays)
    for name in scalar:
        np.testing.assert_allclose(arrays[name], scalar[name], rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("antiwindup", ["back_calculation", "conditional", "none"])
@pytest.mark.parametrize("derivative_on", ["error", "measurement"])
@pytest.mark.parametrize("feedback", ["theta", "omega", "tach_voltage"])
def test_pid_arrays_equal_the_scalar_pid(antiwindup, derivative_on, feedback):
    options = {"antiwindup": antiwindup, "derivative_on": derivative_on, "feedback": feedback}
    gains = [
        PidGains(kp=2.0, ki=40.0, kd=0.05, u_min=-1.0, u_max=1.0, **options),
        PidGains(kp=0.5, ki=5.0, kd=0.0, derivative_time_constant=0.0, **options),
        PidGains(kp=8.0, ki=100.0, kd=0.2, i_min=-0.3, i_max=0.3, u_min=-2.0, u_max=3.0, **options),
    ]
    data = _inputs(1, len(gains))
    _assert_same(_run_scalar([Pid(g) for g in gains], data), _run_arrays(PidArrays(gains), data, 3))


@pytest.mark.parametrize(
    ("boundary_layer", "projection"),
    [("sign", "clip"), ("sat", "clip"), ("tanh", "clip"), ("sign", "eq19"), ("sat", "none")],
)
def test_arsmc_arrays_equal_the_scalar_arsmc(boundary_layer, projection):
    common = {"boundary_layer": boundary_layer, "boundary_width": 0.05, "projection": projection}
    gains = [
        ArsmcGains(
            c=15.0, k_s=15.0, gamma=200.0, k=6.0, inertia_min=5.0, inertia_max=15.0, **common
        ),
        ArsmcGains(c=5.0, k_s=2.0, gamma=5000.0, k=1.0, u_min=-3.0, u_max=3.0, **common),
        ArsmcGains(c=1.0, k_s=0.0, gamma=1e5, k=0.5, inertia_min=9.9, inertia_max=10.1, **common),
    ]
    data = _inputs(2, len(gains))
    scalar = _run_scalar([Arsmc(g) for g in gains], data)
    arrays = _run_arrays(ArsmcArrays(gains), data, 3)
    _assert_same(scalar, arrays)
    j_hat = scalar["J_hat"][np.isfinite(scalar["J_hat"][:, 2]), 2]
    if projection == "clip":
        assert j_hat.min() == pytest.approx(9.9) or j_hat.max() == pytest.approx(10.1)  # projected
    else:  # eq 19 unclipped or no projection: a step crosses the narrow bounds
        assert j_hat.min() < 9.9 - 1e-6 or j_hat.max() > 10.1 + 1e-6


def test_string_options_must_agree_between_sets():
    gains = [PidGains(antiwindup="none"), PidGains(antiwindup="conditional")]
    with pytest.raises(GainError, match="antiwindup"):
        PidArrays(gains)


def test_the_signal_names_are_the_scalar_laws():
    assert PidArrays.SIGNALS is Pid.SIGNALS and ArsmcArrays.SIGNALS is Arsmc.SIGNALS
    assert math.isfinite(PERIOD)
