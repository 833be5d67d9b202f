"""The ``main()`` every node shares: init, build, spin, and a clean shutdown on the way out.

SIGINT (Ctrl-C) shuts rclpy down at once, as rclpy does. SIGTERM asks the node to stop
gracefully (``node.stop_requested``): it finishes the current step, publishes its report and
waits for it to be acknowledged, which is how ``servo-sim run`` stops a run early.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

USER_ERROR = 2


def run_node(
    name: str, build: Callable[[], Any], spin: Callable[[Any], None], args: list[str] | None = None
) -> int:
    """Build a node and spin it; a configuration error prints one line and returns 2."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGINT)
    node = None
    code = 0
    try:
        node = build()
        signal.signal(signal.SIGTERM, lambda signum, frame: setattr(node, "stop_requested", True))
        spin(node)
    except (InvalidParameterValueException, InvalidParameterTypeException, ValueError) as err:
        print(f"{name}: {err}", file=sys.stderr)
        code = USER_ERROR
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
