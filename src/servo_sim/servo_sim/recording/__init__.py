"""Bags: the recorder node, and writing and reading rosbag2 bags with rosbags."""
