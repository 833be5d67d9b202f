"""A reference generator that hangs in its own teardown, as one once did in ``destroy_node``.

It runs the real reference node; once its work is done, ``destroy_node`` never returns and
ignores SIGINT and SIGTERM (``SIG_IGN``: a hang the node's own teardown cannot end), so only
SIGKILL ends it. ``tests/test_shutdown_hang.py`` starts it in place of the real node.
"""

from __future__ import annotations

import signal
import sys
import time

import rclpy.node

from controllers.ros import reference_node


def _hang(self: rclpy.node.Node) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    while True:
        try:
            time.sleep(0.05)
        except BaseException:  # a hang that no signal handler ends
            continue


rclpy.node.Node.destroy_node = _hang

if __name__ == "__main__":
    sys.exit(reference_node.main())
