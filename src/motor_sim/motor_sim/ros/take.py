"""Take every message already queued on a subscription (see :mod:`motor_sim.ros.rclpy_compat`)."""

from __future__ import annotations

from motor_sim.ros.rclpy_compat import queued

__all__ = ["queued"]
