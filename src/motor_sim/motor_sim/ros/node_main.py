"""The ``main()`` every node shares: init, build, spin, and a clean shutdown on the way out."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException

USER_ERROR = 2


def run_node(
    name: str, build: Callable[[], Any], spin: Callable[[Any], None], args: list[str] | None = None
) -> int:
    """Build a node and spin it; a configuration error prints one line and returns 2."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = build()
        spin(node)
    except (InvalidParameterValueException, ValueError) as err:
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
