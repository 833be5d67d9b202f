"""Property-based tests of the control laws: bounded finite commands, J_hat in its bounds
through gain changes, NaN inputs that do not poison the state, and rejected gain changes."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from controllers.arsmc import Arsmc, ArsmcGains
from controllers.base import ControlLaw, GainError, Gains, Measurement, Reference
from controllers.pid import ANTIWINDUP_MODES, DERIVATIVE_SOURCES, FEEDBACK_CHANNELS, Pid, PidGains
from controllers.registry import make_law
from controllers.smc import BOUNDARY_LAYERS, Smc, SmcGains

NAN = math.nan
LAW_OF = {PidGains: Pid, SmcGains: Smc, ArsmcGains: Arsmc}


@st.composite
def limits(draw: st.DrawFn, finite: bool | None = None) -> tuple[float, float]:
    """(low, high) with low < high; infinite on either side unless ``finite``."""
    low = draw(st.floats(-1e6, 1e6))
    high = low + draw(st.floats(1e-3, 1e6))
    if finite is None and draw(st.booleans()):
        low = draw(st.sampled_from([low, -math.inf]))
        high = draw(st.sampled_from([high, math.inf]))
    return low, high


gain_value = st.floats(0.0, 1e3)


@st.composite
def pid_gains(draw: st.DrawFn) -> PidGains:
    u_min, u_max = draw(limits())
    i_min, i_max = draw(limits())
    kp = draw(gain_value | st.just(0.0))
    antiwindup = draw(st.sampled_from(ANTIWINDUP_MODES))
    tt = draw(st.none() | st.floats(1e-4, 10.0))
    if tt is None and antiwindup == "back_calculation" and kp == 0.0:
        tt = 0.01
    return PidGains(
        kp=kp,
        ki=draw(gain_value),
        kd=draw(st.floats(0.0, 10.0)),
        derivative_time_constant=draw(st.just(0.0) | st.floats(1e-5, 0.1)),
        derivative_on=draw(st.sampled_from(DERIVATIVE_SOURCES)),
        u_min=u_min,
        u_max=u_max,
        antiwindup=antiwindup,
        tracking_time_constant=tt,
        i_min=i_min,
        i_max=i_max,
        feedback=draw(st.sampled_from(FEEDBACK_CHANNELS)),
        tach_constant=draw(st.floats(1e-3, 100.0)),
    )


@st.composite
def smc_gains(draw: st.DrawFn) -> SmcGains:
    u_min, u_max = draw(limits())
    return SmcGains(
        c=draw(st.floats(1e-3, 1e3)),
        k=draw(gain_value),
        inertia=draw(st.floats(1e-4, 1e3)),
        boundary_layer=draw(st.sampled_from(BOUNDARY_LAYERS)),
        boundary_width=draw(st.floats(1e-4, 10.0)),
        u_min=u_min,
        u_max=u_max,
    )


@st.composite
def arsmc_gains(draw: st.DrawFn) -> ArsmcGains:
    u_min, u_max = draw(limits())
    j_min = draw(st.floats(1e-3, 100.0))
    j_max = j_min + draw(st.just(0.0) | st.floats(0.0, 100.0))
    j0 = draw(
        st.none() | st.floats(0.0, 1.0).map(lambda f: min(j_min + f * (j_max - j_min), j_max))
    )
    return ArsmcGains(
        c=draw(st.floats(1e-3, 1e3)),
        k_s=draw(gain_value),
        k=draw(gain_value),
        gamma=draw(st.floats(0.0, 1e6)),
        inertia_min=j_min,
        inertia_max=j_max,
        inertia_estimate_initial=j0,
        boundary_layer=draw(st.sampled_from(BOUNDARY_LAYERS)),
        boundary_width=draw(st.floats(1e-4, 10.0)),
        u_min=u_min,
        u_max=u_max,
    )


any_gains = st.one_of(pid_gains(), smc_gains(), arsmc_gains())
big = st.floats(-1e6, 1e6) | st.sampled_from([1e12, -1e12, 0.0])
# (dt, theta, omega, tach_voltage, theta_d, omega_d, accel_d)
sample = st.tuples(st.floats(1e-6, 0.1), big, big, big, big, big, big)
samples = st.lists(sample, min_size=1, max_size=60)


def _inputs(row: tuple) -> tuple[Measurement, Reference]:
    _, theta, omega, tach, theta_d, omega_d, accel_d = row
    return Measurement(theta, omega, tach), Reference(theta_d, omega_d, accel_d)


def _used_fields(gains: Gains) -> set[str]:
    """Input fields (``m.*`` measurement, ``r.*`` reference) a law's update needs."""
    if isinstance(gains, PidGains):
        return {
            "tach_voltage": {"m.tach_voltage", "r.omega"},
            "omega": {"m.omega", "r.omega"},
            "theta": {"m.theta", "r.theta"},
        }[gains.feedback]
    return {"m.theta", "m.omega", "r.theta", "r.omega", "r.accel"}


def _check_bounded(gains: Gains, u: float) -> None:
    assert math.isfinite(u), u
    assert gains.u_min <= u <= gains.u_max


@settings(max_examples=100, deadline=None)
@given(gains=any_gains, rows=samples)
def test_commands_finite_and_within_limits(gains: Gains, rows: list) -> None:
    law = LAW_OF[type(gains)](gains)
    t = 0.0
    for row in rows:
        t += row[0]
        u = law.update(t, *_inputs(row))
        _check_bounded(gains, u)
        assert law.last_command == u
        assert math.isfinite(law.signals["u"])
        if isinstance(law, Arsmc):
            assert gains.inertia_min <= law.signals["J_hat"] <= gains.inertia_max
            assert gains.inertia_min <= law.inertia_estimate <= gains.inertia_max


@settings(max_examples=60, deadline=None)
@given(
    gains=any_gains,
    dts=st.lists(
        st.floats(0.0, 1e-3, exclude_min=True) | st.sampled_from([5e-324, 1e-310, 1e-300]),
        min_size=2,
        max_size=20,
    ),
    rows=samples,
)
@example(  # shrunk by hand from a generated failure
    gains=PidGains(kp=0.0, kd=1.0, derivative_time_constant=0.0, feedback="theta"),
    dts=[5e-324, 5e-324, 1e-3],
    rows=[(0.0,) * 7, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)],
)
def test_commands_stay_finite_for_any_positive_dt(gains: Gains, dts: list, rows: list) -> None:
    """Tiny (even subnormal) steps between updates must not turn de/dt into inf or NaN."""
    law = LAW_OF[type(gains)](gains)
    t = 0.0
    for dt, row in zip(dts, rows * len(dts), strict=False):
        t += dt
        u = law.update(t, *_inputs(row))
        _check_bounded(gains, u)


@settings(max_examples=60, deadline=None)
@given(
    first=arsmc_gains(),
    later=st.lists(arsmc_gains(), min_size=1, max_size=4),
    rows=samples,
)
def test_arsmc_estimate_stays_in_bounds_across_gain_changes(
    first: ArsmcGains, later: list[ArsmcGains], rows: list
) -> None:
    law = Arsmc(first)
    gains = first
    t = 0.0
    for k, row in enumerate(rows):
        if later and k % max(1, len(rows) // (len(later) + 1)) == 0 and k:
            gains = later.pop(0)
            law.set_gains(gains)
            assert gains.inertia_min <= law.inertia_estimate <= gains.inertia_max
        t += row[0]
        u = law.update(t, *_inputs(row))
        _check_bounded(gains, u)
        assert gains.inertia_min <= law.signals["J_hat"] <= gains.inertia_max
        assert gains.inertia_min <= law.inertia_estimate <= gains.inertia_max


FIELDS = ("m.theta", "m.omega", "m.tach_voltage", "r.theta", "r.omega", "r.accel")


def _poisoned(row: tuple, field: str, bad: float) -> tuple[Measurement, Reference]:
    m, r = _inputs(row)
    side, name = field.split(".")
    if side == "m":
        return m._replace(**{name: bad}), r
    return m, r._replace(**{name: bad})


@settings(max_examples=100, deadline=None)
@given(
    gains=any_gains,
    rows=samples,
    bad_steps=st.sets(st.integers(0, 59), min_size=1, max_size=5),
    field=st.sampled_from(FIELDS),
    bad=st.sampled_from([NAN, math.inf, -math.inf]),
)
def test_non_finite_input_returns_nan_and_does_not_poison_the_state(
    gains: Gains, rows: list, bad_steps: set, field: str, bad: float
) -> None:
    law = LAW_OF[type(gains)](gains)
    clean = LAW_OF[type(gains)](gains)  # never sees the poisoned updates
    used = field in _used_fields(gains)
    t = 0.0
    for k, row in enumerate(rows):
        t += row[0]
        if k in bad_steps:
            before = law.last_command
            u = law.update(t, *_poisoned(row, field, bad))
            if used:
                assert math.isnan(u)
                assert all(math.isnan(v) for v in law.signals.values())
                assert law.last_command == before or (
                    math.isnan(before) and math.isnan(law.last_command)
                )
                continue
            assert u == clean.update(t, *_poisoned(row, field, bad))
            continue
        u = law.update(t, *_inputs(row))
        expected = clean.update(t, *_inputs(row))
        assert u == expected
        assert law.signals == clean.signals
        _check_bounded(gains, u)


def _violations(gains: Gains) -> st.SearchStrategy[tuple[str, dict]]:
    """(parameter that must be named, changes) that make ``gains`` invalid."""
    bad_number = st.sampled_from([NAN, "1.0", [1.0], {"a": 1.0}, None, True])
    options: list[st.SearchStrategy] = []
    choices = {*DERIVATIVE_SOURCES, *ANTIWINDUP_MODES, *FEEDBACK_CHANNELS, *BOUNDARY_LAYERS}
    bad_choice = st.text(max_size=8).filter(lambda s: s not in choices) | st.sampled_from(
        [1.0, None]
    )

    def field(name: str, values: st.SearchStrategy) -> None:
        options.append(values.map(lambda v: (name, {name: v})))

    if isinstance(gains, PidGains):
        for name in ("kp", "ki", "kd", "derivative_time_constant"):
            field(name, bad_number | st.floats(-1e9, -1e-9) | st.sampled_from([math.inf]))
        field("tach_constant", bad_number | st.floats(-1e9, 0.0) | st.just(math.inf))
        field("tracking_time_constant", st.floats(-1e9, 0.0) | st.sampled_from([NAN, "x"]))
        for name in ("derivative_on", "antiwindup", "feedback"):
            field(name, bad_choice | st.sampled_from([["error"]]))
        options.append(st.floats(-1e6, 1e6).map(lambda v: ("i_min", {"i_min": v, "i_max": v})))
    elif isinstance(gains, SmcGains):
        for name in ("c", "inertia", "boundary_width"):
            field(name, bad_number | st.floats(-1e9, 0.0) | st.just(math.inf))
        field("k", bad_number | st.floats(-1e9, -1e-9) | st.just(math.inf))
        field("boundary_layer", bad_choice)
    else:
        for name in ("c", "inertia_min", "inertia_max", "boundary_width"):
            field(name, bad_number | st.floats(-1e9, 0.0) | st.just(math.inf))
        for name in ("k", "k_s", "gamma"):
            field(name, bad_number | st.floats(-1e9, -1e-9) | st.just(math.inf))
        field("boundary_layer", bad_choice)
        j_min, j_max = gains.inertia_min, gains.inertia_max
        field(
            "inertia_estimate_initial",
            st.floats(j_max * (1 + 1e-9) + 1e-12, 1e9)
            | st.floats(0.0, j_min * (1 - 1e-9), exclude_max=True)
            | st.sampled_from([NAN, math.inf, "1.0"]),
        )
        options.append(
            st.floats(1.0, 1e3).map(
                lambda f: ("inertia_min", {"inertia_min": j_max * (1 + f), "inertia_max": j_max})
            )
        )
    options.append(
        st.floats(-1e6, 1e6).map(lambda v: ("u_min", {"u_min": v, "u_max": v}))
        | st.floats(1e-3, 1e6).map(lambda d: ("u_min", {"u_min": d, "u_max": -d}))
    )
    return st.one_of(options)


@st.composite
def invalid_change(draw: st.DrawFn) -> tuple[Gains, str, dict]:
    gains = draw(any_gains)
    if isinstance(gains, PidGains) and draw(st.booleans()):
        # The relational rule: back-calculation with kp = 0 and ki > 0 needs Tt.
        changes = {
            "antiwindup": "back_calculation",
            "kp": 0.0,
            "ki": draw(st.floats(1e-6, 1e3)),
            "tracking_time_constant": None,
        }
        return gains, "tracking_time_constant", changes
    name, changes = draw(_violations(gains))
    return gains, name, changes


@settings(max_examples=150, deadline=None)
@given(case=invalid_change(), rows=samples)
def test_invalid_gains_raise_gain_error_naming_the_parameter_and_keep_old_gains(
    case: tuple[Gains, str, dict], rows: list
) -> None:
    gains, name, changes = case
    law: ControlLaw = LAW_OF[type(gains)](gains)
    twin: ControlLaw = LAW_OF[type(gains)](gains)
    split = len(rows) // 2
    t = 0.0
    for row in rows[:split]:
        t += row[0]
        assert law.update(t, *_inputs(row)) == twin.update(t, *_inputs(row))
    bad = dataclasses.replace(gains, **changes)
    with pytest.raises(GainError) as info:
        law.set_gains(bad)
    assert name in str(info.value)
    assert law.gains == gains
    for row in rows[split:]:
        t += row[0]
        u = law.update(t, *_inputs(row))
        assert u == twin.update(t, *_inputs(row))
        assert law.signals == twin.signals
    with pytest.raises(GainError) as info:
        type(gains).from_mapping(bad.as_dict())
    assert name in str(info.value)


KINDS = {PidGains: "pid", SmcGains: "smc", ArsmcGains: "arsmc"}


@settings(max_examples=60, deadline=None)
@given(gains=any_gains, rows=samples)
def test_registry_law_matches_the_class_built_directly(gains: Gains, rows: list) -> None:
    params = {k: (0.0 if v is None else v) for k, v in gains.as_dict().items()}
    via_registry = make_law(KINDS[type(gains)], params)
    direct = LAW_OF[type(gains)](gains)
    assert via_registry.gains == gains
    t = 0.0
    for row in rows:
        t += row[0]
        assert via_registry.update(t, *_inputs(row)) == direct.update(t, *_inputs(row))
