"""PID, SMC and ARSMC control laws kept free of ROS, and the nodes hosting them."""
