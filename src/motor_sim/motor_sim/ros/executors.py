"""The executor every node spins with.

rclpy's experimental EventsExecutor runs the wait-and-dispatch loop in C++ and gives about 2.5x
the lockstep round trips of the SingleThreadedExecutor here (see BENCHMARKS.md), so it is the
default. ``SERVO_SIM_EXECUTOR=single`` selects the SingleThreadedExecutor instead.
"""

from __future__ import annotations

import os

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor

KINDS = ("events", "single")


def executor_kind() -> str:
    """The executor chosen by ``SERVO_SIM_EXECUTOR`` (events by default)."""
    kind = os.environ.get("SERVO_SIM_EXECUTOR", "events")
    if kind not in KINDS:
        raise ValueError(f"SERVO_SIM_EXECUTOR: {kind!r} is not one of {list(KINDS)}")
    return kind


def make_executor(context: Context | None = None) -> Executor:
    """A new executor of the chosen kind for ``context``."""
    if executor_kind() == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)
