"""The two private rclpy internals the nodes rely on, in one place, for the pinned rclpy only.

* ``RCLError``: what ``Publisher.publish`` raises when Fast DDS refuses a sample (a full
  reliable history); rclpy exports it only from its private binding module.
* ``Subscription.handle.take_message``: taking queued messages without an executor round per
  message (:func:`queued`).

``tests/test_compat.py`` fails when the installed rclpy is not :data:`PINNED_VERSION`, so an
upgrade re-checks both against the new release before it is pinned.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from rclpy._rclpy_pybind11 import RCLError

__all__ = ["PINNED_VERSION", "RCLError", "queued"]

#: The ros-jazzy-rclpy release these internals were checked against (requirements.txt).
PINNED_VERSION = "7.1.6"


def queued(subscription: Any) -> Iterator[Any]:
    """Messages (CDR bytes for a raw subscription) queued on ``subscription``, oldest first.

    An executor wake-up rebuilds its wait set in Python, which at lockstep rates costs more than
    handling the message; taking the queue dry after one wake-up turns a burst into one round.
    """
    handle, msg_type, raw = subscription.handle, subscription.msg_type, subscription.raw
    while True:
        with handle:
            item = handle.take_message(msg_type, raw)
        if item is None:
            return
        yield item[0]
