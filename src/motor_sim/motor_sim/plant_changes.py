"""The plant's rules for changes during a run (see :mod:`motor_sim.change_policy`): validated
against the settings table and the model as a whole, the settings fixed for a run refused, a
command source refused unless it is one of the run's, the plant rebuilt at the next step
boundary from its physical state when the change shapes it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from motor_sim import nodes
from motor_sim.change_policy import fixed
from motor_sim.errors import MotorSimError
from motor_sim.plant import Plant
from motor_sim.plant_settings import (
    MODEL_PREFIX,
    SETTINGS_BY_NAME,
    PlantSettings,
    command_source_reason,
    rebuilt,
    resolve_settings,
    source_names,
)

#: Plant settings that shape the run; changing them mid-run would break the step/stamp contract.
STRUCTURAL = (
    "model_file",
    "plant_equations",
    "period",
    "timing_mode",
    "events",
    "realtime_priority",
)
#: Settings that time a lockstep step: a change could make every step wait (a huge command
#: timeout with a silent source, a tiny one no answer beats, a source list without the
#: controllers) or cost seconds (substeps).
STEP_TIMING = ("substeps", "command_timeout", "command_sources")
#: Settings read once, when the run starts: a change would be accepted and do nothing.
READ_AT_START = (
    "duration",
    "startup_timeout",
    "wait_for_subscribers",
    "wait_for_state_subscribers",
    "wait_for_clock_subscribers",
    "wait_for_tach_subscribers",
    "wait_for_observers",
    "initial_position",
    "initial_velocity",
    "initial_current",
    "load_torque_profile",
    "output_torque_rating",  # the gear fitted: its report covers the whole run
)
#: Every plant setting that cannot change during a run (refused with :func:`fixed`).
FIXED_FOR_RUN = (*STRUCTURAL, *STEP_TIMING, *READ_AT_START)

#: The nodes sending commands now, for a plant not told its ``command_sources``.
RunningSources = Callable[[], Iterable[str]]


def owns_plant_parameter(name: str) -> bool:
    """Whether ``name`` is one of the plant's settings or model parameters (not rclpy's own,
    such as ``use_sim_time``, which the plant leaves to rclpy)."""
    return name in SETTINGS_BY_NAME or name.startswith(MODEL_PREFIX)


@dataclass(frozen=True)
class PlantChange:
    """The outcome of a proposed plant change: the settings after it, or why it is refused."""

    settings: PlantSettings | None
    params: dict[str, Any]
    reason: str = ""

    @property
    def accepted(self) -> bool:
        """Whether the change is accepted."""
        return self.settings is not None


def plant_change(
    settings: PlantSettings,
    params: Mapping[str, Any],
    changes: Mapping[str, Any],
    running_sources: RunningSources | None = None,
) -> PlantChange:
    """Validate ``changes`` to the plant running with ``settings`` (flat ``params``) as a whole.

    Names the plant does not own are ignored (left to rclpy); a setting fixed for the run may
    be "changed" only to its current value; the rest must pass :func:`resolve_settings`, which
    holds ``command_source`` to the run's ``command_sources``. A plant not told its sources
    (started by hand) takes a new command source only if ``running_sources`` lists it, when
    given.
    """
    owned = {n: v for n, v in changes.items() if owns_plant_parameter(n)}
    for name, value in owned.items():
        if name in FIXED_FOR_RUN and value != settings.values[name]:
            return PlantChange(None, dict(params), fixed(name))
    proposed = {**params, **owned}
    try:
        new = resolve_settings(proposed)
    except MotorSimError as err:
        return PlantChange(None, dict(params), str(err))
    source = new.command_source
    asks_graph = running_sources is not None and not source_names(new.values)
    if asks_graph and source != settings.command_source:
        reason = command_source_reason(source, sorted(set(running_sources())))
        if reason:
            return PlantChange(None, dict(params), reason)
    return PlantChange(new, proposed)


class PlantChanges:
    """The plant's settings during a run: :func:`plant_change` on :meth:`set`, the plant rebuilt
    at the next step boundary by :meth:`rebuild` (keeping its physical state and step).

    ``running_sources``: the nodes publishing commands now (the ROS shell's view of the graph),
    asked only when the settings list no ``command_sources``; None takes any name then.
    """

    node = nodes.PLANT

    def __init__(
        self,
        params: Mapping[str, Any],
        settings: PlantSettings | None = None,
        running_sources: RunningSources | None = None,
    ) -> None:
        self.params = dict(params)
        self.settings = settings if settings is not None else resolve_settings(self.params)
        self._applied = self.settings
        self.running_sources = running_sources

    def parameters(self) -> tuple[str, ...]:
        return (*SETTINGS_BY_NAME, *(MODEL_PREFIX + n for n in self.settings.model_values))

    def set(self, changes: Mapping[str, Any]) -> str:
        change = plant_change(self.settings, self.params, changes, self.running_sources)
        if not change.accepted:
            return change.reason
        self.params, self.settings = change.params, change.settings
        return ""

    @property
    def command_source(self) -> str:
        """The node whose commands drive the plant (empty: any)."""
        return self.settings.command_source

    def rebuild(self, plant: Plant) -> Plant:
        """The plant with the accepted changes: the same one when they build the same plant."""
        if self._applied is self.settings:
            return plant  # nothing accepted since the last rebuild: the common case, in O(1)
        old, self._applied = self._applied, self.settings
        return rebuilt(plant, old, self.settings)
