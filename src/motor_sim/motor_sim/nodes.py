"""Node names: the contract between the nodes, the orchestrator, the recorder and analysis
(``run.json`` keys, the ``events`` list, ``wait_for``), like :mod:`motor_sim.topics` for topics."""

from __future__ import annotations

PLANT = "motor_sim"
VOLTAGE_SOURCE = "voltage_source"
REFERENCE = "reference_generator"
RECORDER = "recorder"


def controller(kind: str) -> str:
    """The node name of the controller of law ``kind`` (``pid`` -> ``pid_controller``)."""
    return f"{kind}_controller"
