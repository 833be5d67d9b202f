"""servo-sim: run orchestration, rosbag2 recording, export and the command line."""
