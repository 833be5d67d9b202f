"""A reference generator that hangs in its own teardown, as one once did in ``destroy_node``.

It runs the real reference node; once its work is done, ``destroy_node`` never returns and
ignores SIGINT and SIGTERM (the real hang was in C++, where Python's handlers never run), so
only SIGKILL ends it. ``tests/test_shutdown_hang.py`` starts it in place of the real node.
"""

from __future__ import annotations

import sys
import time

import rclpy.node

from controllers.ros import reference_node


def _hang(self: rclpy.node.Node) -> None:
    while True:
        try:
            time.sleep(0.05)
        except BaseException:  # a hang that no signal handler ends
            continue


rclpy.node.Node.destroy_node = _hang

if __name__ == "__main__":
    sys.exit(reference_node.main())
