"""In-process runs with the same classes as the nodes: the lockstep loop, the batch loop, and the
bag a run leaves. No ROS."""
