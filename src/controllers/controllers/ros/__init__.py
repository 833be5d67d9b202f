"""Thin ROS 2 shell hosting the control laws: the controller and reference nodes."""
