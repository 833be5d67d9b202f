"""Message types of the loop and conversion between plant samples and messages."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

__all__ = [
    "Clock",
    "DiagnosticArray",
    "DiagnosticStatus",
    "JointState",
    "JointTrajectory",
    "Vector3Stamped",
    "WrenchStamped",
    "set_stamp",
    "stamp_ns",
]


def stamp_ns(stamp: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp: Time, ns: int) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def event_record(stamp_ns: int, node: str, event, result: str) -> DiagnosticArray:
    """The record of an applied (or rejected) scheduled event, stamped with its step."""
    from diagnostic_msgs.msg import KeyValue

    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, stamp_ns)
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.OK if result == "applied" else DiagnosticStatus.WARN
    status.name = node
    status.message = event.label
    status.values = [
        KeyValue(key="kind", value=event.kind),
        KeyValue(key="name", value=event.name),
        KeyValue(key="value", value=str(event.value)),
        KeyValue(key="t", value=repr(event.t)),
        KeyValue(key="result", value=result),
    ]
    msg.status = [status]
    return msg


def diagnostics(
    stamp_ns: int,
    node: str,
    level: int,
    message: str,
    values: dict[str, str],
    more: tuple[tuple[str, int, str, dict[str, str]], ...] = (),
) -> DiagnosticArray:
    """A /diagnostics message with the drive's status of ``node`` first, then one status per
    ``(label, level, message, values)`` of ``more`` (named ``"<node>: <label>"``)."""
    from diagnostic_msgs.msg import KeyValue

    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, stamp_ns)
    statuses = []
    for label, lvl, text, kv in (("drive", level, message, values), *more):
        status = DiagnosticStatus()
        status.level = bytes([lvl])
        status.name = f"{node}: {label}"
        status.hardware_id = node
        status.message = text
        status.values = [KeyValue(key=k, value=v) for k, v in kv.items()]
        statuses.append(status)
    msg.status = statuses
    return msg
