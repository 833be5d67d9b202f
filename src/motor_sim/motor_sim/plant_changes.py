"""The plant's rules for changes during a run (see :mod:`motor_sim.change_policy`): validated
against the settings table and the model as a whole, structural settings refused, the plant
rebuilt at the next step boundary from its physical state when the change shapes it.
"""

from __future__ import annotations

from collections.abc import Mapping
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
    rebuilt,
    resolve_settings,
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
    settings: PlantSettings, params: Mapping[str, Any], changes: Mapping[str, Any]
) -> PlantChange:
    """Validate ``changes`` to the plant running with ``settings`` (flat ``params``) as a whole.

    Names the plant does not own are ignored (left to rclpy); a structural setting may be
    "changed" only to its current value; the rest must pass :func:`resolve_settings`.
    """
    owned = {n: v for n, v in changes.items() if owns_plant_parameter(n)}
    for name, value in owned.items():
        if name in STRUCTURAL and value != settings.values[name]:
            return PlantChange(None, dict(params), fixed(name))
    proposed = {**params, **owned}
    try:
        new = resolve_settings(proposed)
    except MotorSimError as err:
        return PlantChange(None, dict(params), str(err))
    return PlantChange(new, proposed)


class PlantChanges:
    """The plant's settings during a run: :func:`plant_change` on :meth:`set`, the plant rebuilt
    at the next step boundary by :meth:`rebuild` (keeping its physical state and step)."""

    node = nodes.PLANT

    def __init__(self, params: Mapping[str, Any], settings: PlantSettings | None = None) -> None:
        self.params = dict(params)
        self.settings = settings if settings is not None else resolve_settings(self.params)
        self._applied = self.settings

    def parameters(self) -> tuple[str, ...]:
        return (*SETTINGS_BY_NAME, *(MODEL_PREFIX + n for n in self.settings.model_values))

    def set(self, changes: Mapping[str, Any]) -> str:
        change = plant_change(self.settings, self.params, changes)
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
