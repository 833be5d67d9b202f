"""Take every message already queued on a subscription, without an executor round per message.

An rclpy executor wake-up rebuilds its wait set in Python, which at lockstep rates costs more
than handling the message; taking the queue dry after one wake-up turns a burst into one round.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any


def queued(subscription: Any) -> Iterator[Any]:
    """Messages (CDR bytes for a raw subscription) queued on ``subscription``, oldest first."""
    handle, msg_type, raw = subscription.handle, subscription.msg_type, subscription.raw
    while True:
        with handle:
            item = handle.take_message(msg_type, raw)
        if item is None:
            return
        yield item[0]
