"""QoS profiles of servo-sim, chosen deliberately; every node and tool takes them from here."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep needs every state and every command delivered: one lost command would stall a step
# until the timeout, one lost state would leave a gap in the bag. Reliable with keep-all history
# never drops inside the middleware; volatile because a late joiner must not see old steps.
# (pendulum_control chooses best-effort KeepLast(1) for a hard real-time loop; our realtime mode
# still records every sample, so it keeps the reliable profile too.)
LOCKSTEP = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_ALL,
)
#: The same profile for what must never drop outside the loop too: the recorder's data
#: subscriptions and ``servo-sim replay``'s publishers.
RELIABLE_ALL = LOCKSTEP

#: The publication report (motor_sim.reports): transient_local so a report published before
#: the recorder's subscription matched is still delivered; keep_last 100: one report per node
#: for runs of up to 100 publishing nodes.
REPORT = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)
