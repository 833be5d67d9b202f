"""servo-sim: run orchestration, rosbag2 recording, export and the command line.

The Python API (docs/python_api.md): ``servo_sim.simulate(plant, controller, reference,
duration)`` and ``servo_sim.plant(...)`` from :mod:`servo_sim.api`, imported on first use so
that ``servo-sim --help`` stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["PlantConfig", "plant", "simulate"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from servo_sim import api

        return getattr(api, name)
    raise AttributeError(f"module 'servo_sim' has no attribute {name!r}")
