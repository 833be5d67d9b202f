"""Service calls that survive a lost request or response: send again until one answer comes.

rmw_fastrtps sends a response only to a client whose response reader the server has matched, and
waits at most 100 ms for that match (``rmw_send_response``); a request from a writer the server
has not matched yet is not taken at all. A new participant (``servo-sim param``, a lab slider,
the Foxglove bridge) discovers the node before the node discovers it, and on a loaded machine
that gap can outlast the first request: the call then waits for ever for an answer that was
dropped, and the node only logs "failed to send response (timeout)". Parameter requests are
idempotent (a get, a list, a describe, or a set of the same value), so sending again is safe.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Protocol

#: s before the first resend; each later wait is one period longer (1, 2, 3 ... s).
RESEND_PERIOD = 1.0


class FutureLike(Protocol):
    """What is used of an rclpy Future."""

    def done(self) -> bool: ...
    def result(self) -> Any: ...
    def cancel(self) -> None: ...


def call_resending(
    send: Callable[[], FutureLike],
    wait: Callable[[list[FutureLike], float], None],
    timeout: float,
    resend_period: float = RESEND_PERIOD,
    clock: Callable[[], float] = time.monotonic,
) -> Any:
    """The first answer to ``send()``'s requests within ``timeout`` s, or None.

    ``wait(futures, until)`` returns when one of ``futures`` is done or the ``clock`` reaches
    ``until``. A request unanswered after ``resend_period`` s is sent again (the waits grow by one
    period each time); the futures still pending at the end are cancelled, which frees them in
    the rclpy client.
    """
    deadline = clock() + timeout
    futures: list[FutureLike] = []
    try:
        while True:
            futures.append(send())
            wait(futures, min(deadline, clock() + resend_period * len(futures)))
            for future in futures:
                if future.done() and future.result() is not None:
                    return future.result()
            if clock() >= deadline:
                return None
    finally:
        for future in futures:
            if not future.done():
                future.cancel()
