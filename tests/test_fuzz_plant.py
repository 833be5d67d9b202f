"""Property-based tests of the plant core: saturation, rejection of non-finite commands,
finiteness of the state, energy decay with zero command, and Coulomb stiction."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

from motor_sim import models
from motor_sim.plant import Plant

CONFIG = Path(__file__).resolve().parents[1] / "config"
DC_MOTOR = CONFIG / "models" / "dc_motor.yaml"
INERTIA = CONFIG / "models" / "inertia.yaml"

DC_DEFAULTS = models.load(DC_MOTOR).defaults()


def _scaled(name: str, low: float = 0.2, high: float = 5.0) -> st.SearchStrategy[float]:
    """A value of a positive default parameter scaled by a log-uniform factor."""
    base = DC_DEFAULTS[name]
    return st.floats(math.log(low), math.log(high)).map(lambda f: base * math.exp(f))


dc_values = st.fixed_dictionaries(
    {
        "armature_resistance": _scaled("armature_resistance"),
        "armature_inductance": _scaled("armature_inductance"),
        "torque_constant": _scaled("torque_constant"),
        "rotor_inertia": _scaled("rotor_inertia"),
        "rotor_viscous_friction": _scaled("rotor_viscous_friction"),
        "gear_ratio": st.floats(1.0, 200.0),
        "gear_efficiency": st.floats(0.3, 1.0),
        "load_inertia": st.floats(0.0, 1e-3),
        "load_viscous_friction": st.floats(0.0, 1e-2),
        "load_coulomb_friction": st.sampled_from([0.0, 0.0]) | st.floats(0.0, 0.5),
        "tach_constant": st.floats(0.01, 10.0),
    }
)
inertia_values = st.fixed_dictionaries(
    {
        "inertia": st.floats(0.05, 20.0),
        "viscous_friction": st.floats(0.0, 5.0),
        "coulomb_friction": st.floats(0.0, 5.0),
    }
)

NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
commands = st.lists(
    st.one_of(
        st.floats(-1e12, 1e12),
        st.sampled_from([1e12, -1e12, 0.0]),
        NON_FINITE,
    ),
    min_size=1,
    max_size=200,
)


def _plant(model: str, values: dict, voltage_max: float, initial: dict | None = None) -> Plant:
    path = DC_MOTOR if model == "dc_motor" else INERTIA
    return Plant(models.equations(path, values), 1e-3, 4, voltage_max, initial)


models_and_values = st.one_of(
    st.tuples(st.just("dc_motor"), dc_values), st.tuples(st.just("inertia"), inertia_values)
)


@settings(max_examples=40, deadline=None)
@given(
    model=models_and_values,
    voltage_max=st.floats(0.1, 1e3),
    seq=commands,
    loads=st.floats(-1.0, 1.0),
)
def test_saturation_rejection_and_counts(
    model: tuple[str, dict], voltage_max: float, seq: list[float], loads: float
) -> None:
    plant = _plant(*model, voltage_max)
    twin = _plant(*model, voltage_max)
    last_valid = 0.0  # the model's voltage input default
    rejected = clamped = 0
    for command in seq:
        if math.isfinite(command):
            expected = min(max(command, -voltage_max), voltage_max)
            clamped += expected != command
            last_valid = expected
        else:
            expected = last_valid
            rejected += 1
        applied = plant.step(command, loads)
        assert applied == expected
        assert abs(applied) <= voltage_max
        # The twin only ever sees the voltage the drive applied: a rejected command must not
        # have reached the state in any other way.
        twin.step(expected, loads)
        np.testing.assert_array_equal(plant.x, twin.x)
        assert np.all(np.isfinite(plant.x))
        s = plant.sample()
        assert s.voltage == expected
        for q in ("theta", "omega", "current", "tach_voltage", "torque"):
            if plant.has_output(q):
                assert math.isfinite(getattr(s, q)), q
    assert plant.rejected_commands == rejected
    assert plant.clamped_commands == clamped


@settings(max_examples=25, deadline=None)
@given(model=models_and_values, seq=commands)
def test_without_saturation_finite_commands_pass_unchanged(
    model: tuple[str, dict], seq: list[float]
) -> None:
    plant = _plant(*model, math.inf)
    last = 0.0
    for command in seq[:100]:
        applied = plant.step(command)
        if math.isfinite(command):
            last = command
        assert applied == last
        assert np.all(np.isfinite(plant.x))
    assert plant.clamped_commands == 0
    assert plant.rejected_commands == sum(not math.isfinite(c) for c in seq[:100])


def _dc_energy(values: dict, s) -> float:
    n = values["gear_ratio"]
    j_eq = n * n * values["rotor_inertia"] + values["load_inertia"]
    return 0.5 * values["armature_inductance"] * s.current**2 + 0.5 * j_eq * s.omega**2


@settings(max_examples=40, deadline=None)
@given(
    values=dc_values,
    omega0=st.floats(-50.0, 50.0).filter(lambda w: abs(w) > 1e-3),
    current0=st.floats(-2.0, 2.0),
    seq=st.lists(st.sampled_from([0.0, -0.0, math.nan]), min_size=50, max_size=300),
)
def test_dc_motor_zero_command_only_loses_energy(
    values: dict, omega0: float, current0: float, seq: list[float]
) -> None:
    # An ideal gear (efficiency 1) stores no energy and conserves power, so the stored energy
    # 0.5 L i^2 + 0.5 (n^2 J_m + J_L) w^2 can only decay through R_a, B_m, B_L and F_c.
    values = {**values, "gear_efficiency": 1.0}
    plant = _plant("dc_motor", values, 12.0, {"omega": omega0, "current": current0})
    energy = _dc_energy(values, plant.sample())
    floor = 1e-12 * energy  # round-off of the exact step, relative to the initial energy
    for command in seq:  # NaN is rejected and the held 0 V stays applied
        plant.step(command)
        s = plant.sample()
        now = _dc_energy(values, s)
        assert now <= energy * (1.0 + 1e-9) + floor
        energy = now


@settings(max_examples=40, deadline=None)
@given(
    values=inertia_values,
    omega0=st.floats(-50.0, 50.0),
    seq=st.lists(st.sampled_from([0.0, math.nan, math.inf]), min_size=20, max_size=300),
)
def test_inertia_zero_command_speed_magnitude_never_increases(
    values: dict, omega0: float, seq: list[float]
) -> None:
    plant = _plant("inertia", values, 10.0, {"omega": omega0})
    speed = abs(omega0)
    for command in seq:
        plant.step(command)
        now = abs(plant.sample().omega)
        assert now <= speed * (1.0 + 1e-12)
        speed = now


stick_cases = {
    "inertia": st.floats(0.05, 20.0),
    "viscous": st.floats(0.0, 5.0),
    "coulomb": st.floats(0.1, 5.0),
    "fractions": st.lists(st.floats(-0.9, 0.9), min_size=1, max_size=100),
    "reach": st.floats(0.01, 1.0),
    "direction": st.sampled_from([-1.0, 1.0]),
}
STICK_PERIOD, STICK_STEPS = 0.02, 100


def _stick_run(inertia, viscous, coulomb, fractions, reach, direction):
    """J w' = u - b w - F_c sign(w) with |u| <= 0.9 F_c: the shaft stops within
    J |w0| / (0.1 F_c) s. Yields (step, sample) with |w| checked never to grow."""
    t_stop = 0.5 * STICK_STEPS * STICK_PERIOD * reach  # bound on the stopping time, in s
    omega0 = direction * t_stop * 0.1 * coulomb / inertia
    values = {"inertia": inertia, "viscous_friction": viscous, "coulomb_friction": coulomb}
    eqs = models.equations(INERTIA, values)
    plant = Plant(eqs, STICK_PERIOD, 10, math.inf, {"omega": omega0})
    for k in range(STICK_STEPS):
        plant.step(fractions[k % len(fractions)] * coulomb)
        yield k, t_stop, plant.sample()


# The shrink phase is skipped (it takes ~20 s on a failure); the @example is a shrunk case.
@settings(max_examples=30, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(**stick_cases)
@example(
    inertia=1.0323751812594384,
    viscous=0.0,
    coulomb=1.0,
    fractions=[0.5],
    reach=1.0,
    direction=-1.0,
)
def test_inertia_sticks_exactly_when_command_within_coulomb_level(**case) -> None:
    """Stiction is exact: once w reaches 0 it stays exactly 0 and theta is frozen."""
    stopped_at = None
    theta_stopped = math.nan
    omega = math.nan
    t_stop = math.nan
    for k, t_stop, s in _stick_run(**case):  # noqa: B007 (t_stop is used after the loop)
        omega = s.omega
        if stopped_at is not None:
            assert s.omega == 0.0, f"slipped to {s.omega!r} at step {k} (stopped at {stopped_at})"
            assert s.theta == theta_stopped
        elif s.omega == 0.0:
            stopped_at, theta_stopped = k, s.theta
    assert stopped_at is not None, f"never exactly 0: still at {omega!r} rad/s"
    assert (stopped_at + 1) * STICK_PERIOD <= t_stop + 2 * STICK_PERIOD


@settings(max_examples=30, deadline=None)
@given(**stick_cases)
def test_inertia_stops_and_speed_never_grows_beyond_round_off(**case) -> None:
    """The physics, with round-off allowed: |w| only decreases while slipping, the shaft is
    (numerically) at rest by the bound on the stopping time and does not move after it."""
    omega0 = None
    speed = math.inf
    theta_stop = None
    for k, t_stop, s in _stick_run(**case):
        omega0 = omega0 if omega0 is not None else abs(s.omega) + 1.0
        tol = 1e-12 * omega0
        assert abs(s.omega) <= speed + tol
        speed = abs(s.omega)
        if (k + 1) * STICK_PERIOD > t_stop + 2 * STICK_PERIOD:
            assert abs(s.omega) <= tol
            theta_stop = s.theta if theta_stop is None else theta_stop
            assert abs(s.theta - theta_stop) <= tol
