"""Publication reports as ROS messages: the QoS of the report topic and the message builder.

The protocol itself (topic, type, parsing, summing) is :mod:`motor_sim.reports`, which needs no
ROS; its names are re-exported here for the nodes.
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from motor_sim.reports import (
    REPORT_MESSAGE,
    REPORT_TOPIC,
    REPORT_TYPE,
    ReportError,
    parse_report,
    summed_counts,
)
from motor_sim.ros import qos

__all__ = [
    "REPORT_MESSAGE",
    "REPORT_QOS",
    "REPORT_TOPIC",
    "REPORT_TYPE",
    "ReportError",
    "make_report",
    "parse_report",
    "summed_counts",
]

REPORT_QOS = qos.REPORT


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
