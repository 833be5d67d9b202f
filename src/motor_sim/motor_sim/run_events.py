"""The JSON-lines protocol by which a node tells ``servo-sim run`` how it is doing.

A node prints one JSON object per line on stdout (``{"event": NAME, ...}``); the orchestrator
reads them (``parse``) to follow progress and to know when each node's work is done, without
being another ROS subscriber. No rclpy here: the reader side runs without ROS.
"""

from __future__ import annotations

import json
from typing import Any

PROGRESS = "progress"
SAFE_STATE = "safe_state"
COMMANDS_RESUMED = "commands_resumed"
PLANT_FINISHED = "plant_finished"
RECORDER_FINISHED = "recorder_finished"
#: A node's work is done (its report is out); what follows is only its teardown.
NODE_FINISHED = "node_finished"


def emit(event: str, **fields: Any) -> None:
    """Print one event line on stdout, flushed at once."""
    print(json.dumps({"event": event, **fields}), flush=True)


def parse(line: str) -> dict[str, Any] | None:
    """The event on ``line``, or None when the line is not one."""
    text = line.strip()
    if not text.startswith("{"):
        return None
    try:
        event = json.loads(text)
    except json.JSONDecodeError:
        return None
    return event if isinstance(event, dict) and "event" in event else None
