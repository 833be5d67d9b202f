"""A node in the test's domain that leaves on a line on stdin, deleting its participant as a
node does at the end of a run (its peers then run a participant-removed callback)."""

from __future__ import annotations

import os
import sys

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions


def main() -> None:
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("discovery_peer", context=context)
    print("discovery_peer: ready", flush=True)
    sys.stdin.readline()
    node.destroy_node()
    context.try_shutdown()
    context.destroy()  # the participant is deleted: peers are told it left
    print("discovery_peer: left", flush=True)
    os._exit(0)


if __name__ == "__main__":
    main()
