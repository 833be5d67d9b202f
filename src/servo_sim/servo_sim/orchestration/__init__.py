"""Runs through real ROS processes: the run, node processes, domain reservations, split hosts."""
