"""What reads a run: the per-step table and CSV export, metrics, plots. No ROS."""
