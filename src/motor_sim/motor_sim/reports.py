"""Publication reports: how each publishing node tells the recorder what it sent (pure part).

When a publishing node of a run finishes, it publishes one ``diagnostic_msgs/msg/DiagnosticStatus``
on ``/servo_sim/publication_report`` with ``name`` = node name, ``message`` = ``"final"`` and one
``KeyValue(key=topic, value=str(count))`` per topic it published. The recorder finishes when every
awaited node has reported and it has received at least the summed counts of every recorded topic.

The topic is transient_local so a report published before the recorder's subscription matched is
still delivered; keep_last 100 keeps one report per node for runs of up to 100 publishing nodes.

This module is the protocol without ROS (names, parsing, summing), so the analysis of a bag needs
no rclpy; :mod:`motor_sim.ros.reports` builds the messages and holds the QoS.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from motor_sim.errors import MotorSimError
from motor_sim.topics import PUBLICATION_REPORT

REPORT_TOPIC = PUBLICATION_REPORT
REPORT_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
REPORT_MESSAGE = "final"
#: s a finishing node gives reliable subscribers to acknowledge its last messages and report
#: (a dead subscriber never does; it must not hold the node).
ACK_TIMEOUT = 5.0


class ReportError(MotorSimError, ValueError):
    """A message on the report topic is not a well-formed publication report."""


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
