"""Publication reports: how each publishing node tells the recorder what it sent.

When a publishing node of a run finishes, it publishes one ``diagnostic_msgs/msg/DiagnosticStatus``
on ``/servo_sim/publication_report`` with ``name`` = node name, ``message`` = ``"final"`` and one
``KeyValue(key=topic, value=str(count))`` per topic it published. The recorder finishes when every
awaited node has reported and it has received at least the summed counts of every recorded topic.

The topic is transient_local so a report published before the recorder's subscription matched is
still delivered; keep_last 100 keeps one report per node for runs of up to 100 publishing nodes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from motor_sim.errors import MotorSimError
from motor_sim.topics import PUBLICATION_REPORT

REPORT_TOPIC = PUBLICATION_REPORT
REPORT_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
REPORT_MESSAGE = "final"

REPORT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)


class ReportError(MotorSimError, ValueError):
    """A message on the report topic is not a well-formed publication report."""


def make_report(node_name: str, counts: Mapping[str, int]) -> DiagnosticStatus:
    """Build the final publication report of a node.

    Parameters
    ----------
    node_name
        Name of the publishing node (what the recorder's ``wait_for`` lists).
    counts
        Topic name -> number of messages the node published on it (>= 0).

    Returns
    -------
    DiagnosticStatus
        level OK, ``message`` = ``"final"``, one KeyValue per topic, sorted by topic.
    """
    if not node_name:
        raise ReportError("publication report needs a node name")
    values = []
    for topic, count in sorted(counts.items()):
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ReportError(f"count of {topic!r} must be an int >= 0, got {count!r}")
        values.append(KeyValue(key=topic, value=str(count)))
    return DiagnosticStatus(
        level=DiagnosticStatus.OK,
        name=node_name,
        message=REPORT_MESSAGE,
        hardware_id="",
        values=values,
    )


def parse_report(msg: Any) -> tuple[str, dict[str, int]]:
    """Return ``(node_name, counts)`` of a publication report.

    Works on rclpy messages and on rosbags-deserialized messages alike (only the attributes
    ``name``, ``message`` and ``values[i].key/.value`` are used).

    Raises
    ------
    ReportError
        ``message`` is not ``"final"``, the name is empty, or a value is not an int >= 0.
    """
    name = str(msg.name)
    if not name:
        raise ReportError("publication report without a node name")
    if msg.message != REPORT_MESSAGE:
        raise ReportError(f"report of {name!r} has message {msg.message!r}, not 'final'")
    return name, _counts(name, msg.values)


def _counts(name: str, values: Iterable[Any]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for kv in values:
        try:
            count = int(kv.value)
        except ValueError:
            raise ReportError(f"report of {name!r}: {kv.key!r} = {kv.value!r} is no int") from None
        if count < 0:
            raise ReportError(f"report of {name!r}: {kv.key!r} has negative count {count}")
        counts[str(kv.key)] = counts.get(str(kv.key), 0) + count
    return counts


def summed_counts(reports: Mapping[str, Mapping[str, int]]) -> dict[str, int]:
    """Sum per-topic counts over the reports of several nodes (node name -> counts)."""
    total: dict[str, int] = {}
    for counts in reports.values():
        for topic, count in counts.items():
            total[topic] = total.get(topic, 0) + count
    return total
