"""Topic names and the message types carried on them: the contract users script against.

common_interfaces has no stamped scalar (ROS policy, ros/common_msgs#49, favours semantic types),
and a custom interface package would need rosidl and CMake, which the PyPI wheels do not ship.
Scalar signals therefore travel as ``geometry_msgs/Vector3Stamped`` with the value in ``vector.x``
(y and z are zero), so every sample carries the simulation time of the step it belongs to.
"""

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
TACH_VOLTAGE = "/motor/tach_voltage"
CURRENT = "/motor/current"
VOLTAGE = "/motor/voltage"
VOLTAGE_COMMAND = "/motor/voltage_command"
LOAD_TORQUE = "/motor/load_torque"
APPLIED_LOAD_TORQUE = "/motor/applied_load_torque"
REFERENCE = "/reference"
#: The plant's whole state of one step in one message (the loop's critical path): what the
#: controllers, the reference generator and the voltage source take, and what the recorder
#: derives the plant's contract topics from (:data:`DERIVED_FROM_STATE`).
STATE = "/motor/state"
DIAGNOSTICS = "/diagnostics"
PUBLICATION_REPORT = "/servo_sim/publication_report"
EVENTS = "/servo_sim/events"

OUTPUT_JOINT = "output_shaft"

#: A controller's internal signals, one message per step: ``sensor_msgs/JointState`` used as a
#: stamped array of named float64 values (``name`` = signal names, ``position`` = values).
SIGNALS_TYPE = "sensor_msgs/msg/JointState"


#: ``/motor/state``'s values, in message order (``tach_voltage`` and ``current`` only when the
#: model has them); ``header.frame_id`` names the source of the applied voltage command, as
#: /motor/voltage's does.
STATE_FIELDS = ("theta", "omega", "torque", "tach_voltage", "voltage", "current")

#: The plant's contract topics carried by ``/motor/state``: published on the wire only while they
#: have subscribers (a live view, a bridge, a user's node), and written into the bag by the
#: recorder from ``/motor/state``, byte for byte what the plant would publish.
DERIVED_FROM_STATE = (CLOCK, JOINT_STATES, TACH_VOLTAGE, VOLTAGE, CURRENT)


def controller_signals(node: str) -> str:
    """``/<node>/signals``: the topic carrying all of a controller's signals of one step."""
    return f"/{node}/signals"


# Topic -> ROS 2 message type name (what the recorder records; README's table lists them).
MESSAGE_TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    TACH_VOLTAGE: "geometry_msgs/msg/Vector3Stamped",
    CURRENT: "geometry_msgs/msg/Vector3Stamped",
    VOLTAGE: "geometry_msgs/msg/Vector3Stamped",
    VOLTAGE_COMMAND: "geometry_msgs/msg/Vector3Stamped",
    LOAD_TORQUE: "geometry_msgs/msg/WrenchStamped",
    APPLIED_LOAD_TORQUE: "geometry_msgs/msg/WrenchStamped",
    REFERENCE: "trajectory_msgs/msg/JointTrajectory",
    STATE: SIGNALS_TYPE,
    EVENTS: "diagnostic_msgs/msg/DiagnosticArray",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}
