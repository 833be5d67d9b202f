"""What the drive does around the plant, free of ROS: the command mailbox, the peer gate before
step 0, the command watchdog and the pacing of the two stepping loops. The plant node
(:mod:`motor_sim.ros.plant_node`) only adapts these to topics and parameters."""

from motor_sim.drive.mailbox import CommandMailbox
from motor_sim.drive.pacing import Deadlines, wait_for
from motor_sim.drive.peer_gate import PeerGate
from motor_sim.drive.watchdog import Watchdog

__all__ = ["CommandMailbox", "Deadlines", "PeerGate", "Watchdog", "wait_for"]
