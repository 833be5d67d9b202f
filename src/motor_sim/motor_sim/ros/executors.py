"""The executor every node spins with, and the one way a node leaves it.

rclpy's experimental EventsExecutor runs the wait-and-dispatch loop in C++ and gives more
lockstep round trips than the SingleThreadedExecutor (ratio in BENCHMARKS.md), so it is the
default. ``SERVO_SIM_EXECUTOR=single`` selects the SingleThreadedExecutor instead.

:func:`spinning` is how every node uses one: the node is removed and the executor shut down
before the node is destroyed. A node destroyed while an executor still holds its handles can
wait in ``destroy_node`` for ever (``make demo`` once hung there).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor

from motor_sim.errors import MotorSimError
from motor_sim.ros import teardown

KINDS = ("events", "single")
#: s an executor may take to finish a callback still running when the node leaves it.
SHUTDOWN_TIMEOUT = 2.0


def executor_kind() -> str:
    """The executor chosen by ``SERVO_SIM_EXECUTOR`` (events by default)."""
    kind = os.environ.get("SERVO_SIM_EXECUTOR", "events")
    if kind not in KINDS:
        raise MotorSimError(f"SERVO_SIM_EXECUTOR: {kind!r} is not one of {list(KINDS)}")
    return kind


def make_executor(context: Context | None = None, kind: str | None = None) -> Executor:
    """A new executor of ``kind`` (default: the chosen kind) for ``context``."""
    if (kind or executor_kind()) == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


@contextmanager
def spinning(node: Any, kind: str | None = None) -> Iterator[Executor]:
    """An executor holding ``node`` for the ``with`` block; on leaving it (also by an
    exception) the node is removed and the executor shut down, so nothing holds the node's
    handles when it is destroyed."""
    executor = make_executor(node.context, kind)
    executor.add_node(node)
    try:
        yield executor
    finally:
        release(executor, node)


def release(executor: Executor, node: Any) -> None:
    """Take ``node`` out of ``executor`` and shut the executor down (in a node process, its
    teardown begins here: :func:`motor_sim.ros.teardown.begin`)."""
    teardown.begin()
    executor.remove_node(node)
    executor.shutdown(timeout_sec=SHUTDOWN_TIMEOUT)
