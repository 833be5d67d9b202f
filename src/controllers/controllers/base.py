"""Common shape of the control laws: inputs, gains with validation, and the time bookkeeping.

Modelled on control_toolbox's ``Pid`` (the law without a node): gains are validated as a whole,
``dt`` comes from consecutive ``t`` values, ``dt == 0`` holds the last command, ``dt < 0``
raises, and a non-finite input returns NaN without touching the law's state.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, NamedTuple, Self, TypeVar

from controllers.errors import ControllersError

NAN = float("nan")


class GainError(ControllersError, ValueError):
    """Gains are invalid; the message names the parameter, its value and the allowed range."""


class Measurement(NamedTuple):
    """What the drive measures: angle (rad), speed (rad/s), tachogenerator voltage (V).

    Immutable; a named tuple because every step of a loop makes one (``_replace`` for a copy)."""

    theta: float = NAN
    omega: float = NAN
    tach_voltage: float = NAN


class Reference(NamedTuple):
    """Desired angle theta_d (rad) and its derivatives theta_d' (rad/s), theta_d'' (rad/s^2).

    Immutable; a named tuple like :class:`Measurement`."""

    theta: float = NAN
    omega: float = NAN
    accel: float = NAN


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Gains:
    """Base of the per-law gain sets: frozen, validated as a whole by :meth:`validate`."""

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first parameter out of its range."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float | int) and not isinstance(value, bool) and math.isnan(value):
                self._fail(f.name, value, "must not be NaN")

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any]) -> Self:
        """Build and validate gains from a mapping (YAML or ROS parameters); unknown keys fail."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - names)
        if unknown:
            raise GainError(
                f"{cls.__name__}.{unknown[0]}: unknown parameter (allowed: {sorted(names)})"
            )
        gains = cls(**dict(params))
        gains.validate()
        return gains

    def as_dict(self) -> dict[str, Any]:
        """The gains as a plain mapping, e.g. to declare them as ROS parameters."""
        return dataclasses.asdict(self)

    # -- helpers for subclasses' validate() ------------------------------------------------------

    def _fail(self, name: str, value: Any, rule: str) -> None:
        raise GainError(f"{type(self).__name__}.{name} = {value!r}: {rule}")

    def _real(self, name: str, *, finite: bool = True) -> float:
        value = getattr(self, name)
        if not _is_real(value):
            self._fail(name, value, "must be a real number")
        if math.isnan(value) or (finite and not math.isfinite(value)):
            self._fail(name, value, "must be finite")
        return float(value)

    def _positive(self, name: str) -> float:
        value = self._real(name)
        if value <= 0.0:
            self._fail(name, value, "must be > 0")
        return value

    def _nonnegative(self, name: str) -> float:
        value = self._real(name)
        if value < 0.0:
            self._fail(name, value, "must be >= 0")
        return value

    def _choice(self, name: str, allowed: Iterable[str]) -> str:
        value = getattr(self, name)
        allowed = tuple(allowed)
        if value not in allowed:
            self._fail(name, value, f"must be one of {list(allowed)}")
        return str(value)

    def _ordered(self, low: str, high: str, *, strict: bool = True) -> None:
        lo = self._real(low, finite=False)
        hi = self._real(high, finite=False)
        if (lo >= hi) if strict else (lo > hi):
            relation = "<" if strict else "<="
            raise GainError(
                f"{type(self).__name__}.{low} = {lo!r}, {high} = {hi!r}: "
                f"must satisfy {low} {relation} {high}"
            )


G = TypeVar("G", bound=Gains)


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to ``[low, high]`` (infinite limits allowed)."""
    return min(max(value, low), high)


class ControlLaw(ABC, Generic[G]):
    """A control law: ``update(t, measurement, reference) -> command``, free of ROS.

    Subclasses implement :meth:`_step` (one update with ``dt >= 0`` and finite inputs),
    :meth:`_inputs` (the values the law needs, checked for finiteness) and :meth:`_reset_state`.
    """

    #: Names of :attr:`signals`, in a stable order.
    SIGNALS: ClassVar[tuple[str, ...]] = ()
    #: Gain class accepted by :meth:`set_gains`.
    GAINS: ClassVar[type[Gains]] = Gains

    def __init__(self, gains: G) -> None:
        self._check_type(gains)
        gains.validate()
        self._gains: G = gains
        self._t_prev: float | None = None
        self._u_last = NAN
        self._values: tuple[float, ...] = (NAN,) * len(self.SIGNALS)
        self.reset()

    @property
    def gains(self) -> G:
        """The gains in use."""
        return self._gains

    def set_gains(self, gains: G) -> None:
        """Replace the gains after validating them as a whole; on failure the old gains stay."""
        self._check_type(gains)
        gains.validate()
        old = self._gains
        self._gains = gains
        self._gains_changed(old)

    def reset(self) -> None:
        """Forget time, last command and internal state (integrators, filters, estimates)."""
        self._t_prev = None
        self._u_last = NAN
        self._values = (NAN,) * len(self.SIGNALS)
        self._reset_state()

    @property
    def signals(self) -> dict[str, float]:
        """Internal signals at the last update by name (NaN before the first update)."""
        return dict(zip(self.SIGNALS, self._values, strict=True))

    def signal_values(self) -> tuple[float, ...]:
        """The signals at the last update in :attr:`SIGNALS` order, as :meth:`_step` gave them
        (what a loop recording every step stores)."""
        return self._values

    @property
    def last_command(self) -> float:
        """The last finite command returned (NaN before the first update)."""
        return self._u_last

    def update(self, t: float, measurement: Measurement, reference: Reference) -> float:
        """Command (V or effort units) at time ``t`` (s).

        ``dt`` is ``t`` minus the time of the last successful update (0 on the first call).
        ``dt == 0`` after the first call returns the last command unchanged; ``dt < 0`` or a
        non-finite ``t`` raises ``ValueError``; non-finite required inputs return NaN and leave
        the state as it was, so the next finite call continues as if this one never happened.
        An update whose finite inputs overflow (a derivative over a subnormal ``dt``) is treated
        like ``dt == 0``: the last command is held and the state kept.
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t = {t!r}: time must be finite")
        if self._t_prev is None:
            dt = 0.0
        else:
            dt = t - self._t_prev
            if dt < 0.0:
                raise ValueError(f"t = {t!r} is before the previous update at {self._t_prev!r}")
            if dt == 0.0:
                return self._u_last
        if not all(map(math.isfinite, self._inputs(measurement, reference))):
            self._values = (NAN,) * len(self.SIGNALS)
            return NAN
        snapshot = self._snapshot()
        u, values = self._step(dt, measurement, reference)
        if not math.isfinite(u):
            # Finite inputs can still overflow (a derivative over a subnormal dt): treat the
            # update like dt == 0, holding the last command with the state as it was.
            self._restore(snapshot)
            return self._u_last
        self._t_prev = t
        self._u_last = u
        self._values = values
        return u

    def _snapshot(self) -> dict[str, Any]:
        """The law's internal state (its attributes), to restore after a refused update."""
        return dict(vars(self))

    def _restore(self, snapshot: dict[str, Any]) -> None:
        vars(self).clear()
        vars(self).update(snapshot)

    # -- for subclasses --------------------------------------------------------------------------

    @abstractmethod
    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        """The input values this law uses (all must be finite for an update)."""

    @abstractmethod
    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        """One update over ``dt`` s (0 on the first call); returns the command and the signals
        in :attr:`SIGNALS` order (a tuple: a loop stores it as it is, every step)."""

    @abstractmethod
    def _reset_state(self) -> None:
        """Reset integrators, filters and estimates."""

    def _gains_changed(self, old: G) -> None:
        """Hook after new gains were accepted (e.g. to re-clamp state to new limits)."""

    def _check_type(self, gains: Any) -> None:
        if not isinstance(gains, self.GAINS):
            raise GainError(
                f"{type(self).__name__} needs {self.GAINS.__name__}, got {type(gains).__name__}"
            )
