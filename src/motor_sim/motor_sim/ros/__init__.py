"""Thin ROS 2 shell around the plant core: nodes, QoS and message conversion."""
