"""QoS profiles of the servo loop, chosen deliberately."""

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
