"""Publishing that never drops: wait for slow reliable subscribers instead of failing.

With reliable keep-all QoS, Fast DDS refuses a sample ("cannot publish data") once the writer's
history is full of samples a subscriber has not acknowledged yet, typically a recorder that
fell behind. Retrying after a short pause turns that into back-pressure: the lockstep loop slows
to the pace of its slowest subscriber and nothing is lost.
"""

from __future__ import annotations

import time
from typing import Any

from motor_sim.reports import ACK_TIMEOUT
from motor_sim.ros.rclpy_compat import RCLError

RETRY_PAUSE = 0.001
RETRY_LIMIT = 60.0

__all__ = [
    "ACK_TIMEOUT",
    "RETRY_LIMIT",
    "RETRY_PAUSE",
    "publish",
    "wait_for_acks",
    "warn_unacknowledged",
]


def publish(publisher: Any, msg: Any) -> None:
    """Publish ``msg``, retrying for up to RETRY_LIMIT seconds while the history is full."""
    try:
        publisher.publish(msg)
        return
    except RCLError:
        pass
    deadline = time.monotonic() + RETRY_LIMIT
    while True:
        time.sleep(RETRY_PAUSE)
        try:
            publisher.publish(msg)
            return
        except RCLError:
            if time.monotonic() > deadline:
                raise



def wait_for_acks(publishers: list[Any], timeout: float) -> list[str]:
    """Wait until every publisher's samples are acknowledged, ``timeout`` s in all; the topics
    still unacknowledged at the end (empty: all were)."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout
    late = []
    for pub in publishers:
        remaining = max(deadline - time.monotonic(), 0.0)
        if not pub.wait_for_all_acked(Duration(seconds=remaining)):
            late.append(pub.topic_name)
    return late


def warn_unacknowledged(logger: Any, late: list[str], timeout: float) -> None:
    """Say in the node's log which topics a subscriber had not acknowledged when it left:
    their unacknowledged samples go with the node (a recorder then misses them)."""
    if late:
        logger.warning(
            f"samples on {', '.join(late)} not acknowledged by every subscriber within "
            f"{timeout:g} s; leaving anyway"
        )
