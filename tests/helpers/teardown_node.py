"""A minimal node run through the project's ``run_node``, with one teardown problem injected.

``slow_exit``: an ``atexit`` handler that sleeps 60 s stands in for the interpreter's
finalization, which beside a CPU hog took 4-14 s in a controller process after its node was torn
down. ``hang``: ``destroy_node`` loops and swallows every exception, a hang no KeyboardInterrupt
ends. It prints ``teardown_node: in teardown`` once its teardown has begun. ``on_stdin``: no
problem; the node's work ends when a line arrives on stdin (a test decides when it tears down).
``tests/test_node_teardown.py`` starts it.
"""

from __future__ import annotations

import atexit
import sys
import time

import rclpy.node

from motor_sim.ros.executors import spinning
from motor_sim.ros.node_main import run_node

IN_TEARDOWN = "teardown_node: in teardown"


def _hang(self: rclpy.node.Node) -> None:
    print(IN_TEARDOWN, flush=True)
    while True:
        try:
            time.sleep(0.05)
        except BaseException:  # a hang that no KeyboardInterrupt ends
            continue


def _spin(node: rclpy.node.Node) -> None:
    with spinning(node) as executor:
        executor.spin_once(timeout_sec=0.01)


def _spin_until_stdin(node: rclpy.node.Node) -> None:
    with spinning(node) as executor:
        executor.spin_once(timeout_sec=0.01)
        print("teardown_node: waiting", flush=True)
        sys.stdin.readline()


def main(problem: str) -> int:
    if problem == "slow_exit":
        atexit.register(time.sleep, 60.0)
    elif problem == "hang":
        rclpy.node.Node.destroy_node = _hang
    spin = _spin_until_stdin if problem == "on_stdin" else _spin
    return run_node("teardown_node", lambda: rclpy.node.Node("teardown_node"), spin, sys.argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
