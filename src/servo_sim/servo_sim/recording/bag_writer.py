"""Write the loop's messages straight to a rosbag2 bag with rosbags (no rclpy), for in-process runs.

The topics, types, stamps and log times are those the recorder writes for a run through ROS, so
export, plots and metrics read both kinds of run the same way.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from motor_sim import model_cache, topics
from servo_sim.recording import cdr_bulk as cdr

REPORT_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"


@functools.lru_cache(maxsize=1)
def jazzy_typestore() -> Any:
    """rosbags' ROS 2 Jazzy type store: 0.2-0.5 s to build, so only on first use."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def __getattr__(name: str) -> Any:
    if name == "TYPESTORE":  # the module constant of earlier versions, now built on first use
        return jazzy_typestore()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Types:
    def __getitem__(self, msgtype: str) -> Any:
        return jazzy_typestore().types[msgtype]


_T = _Types()


def definition(msgtype: str) -> tuple[str, str]:
    """``(msgdef, rihs01)`` of a message type, as rosbags computes them (cached on disk)."""
    from importlib.metadata import version

    def compute() -> tuple[str, str]:
        store = jazzy_typestore()
        return store.generate_msgdef(msgtype, ros_version=2)[0], store.hash_rihs01(msgtype)

    return model_cache.cached("msgdef", model_cache.key(version("rosbags"), msgtype), compute)


def _time(ns: int) -> Any:
    sec, nanosec = divmod(ns, 1_000_000_000)
    return _T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _header(ns: int, frame_id: str = "") -> Any:
    return _T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame_id)


def scalar(ns: int, value: float, frame_id: str = "") -> Any:
    """A Vector3Stamped carrying ``value`` in ``vector.x`` (``frame_id``: the publishing node)."""
    return _T["geometry_msgs/msg/Vector3Stamped"](
        header=_header(ns, frame_id),
        vector=_T["geometry_msgs/msg/Vector3"](x=float(value), y=0.0, z=0.0),
    )


def joint_state(ns: int, theta: float, omega: float, torque: float) -> Any:
    """The output shaft's JointState."""
    return _T["sensor_msgs/msg/JointState"](
        header=_header(ns),
        name=[topics.OUTPUT_JOINT],
        position=np.array([theta]),
        velocity=np.array([omega]),
        effort=np.array([torque]),
    )


def named_values(ns: int, names: Iterable[str], values: Iterable[float]) -> Any:
    """A controller's signals of one step: JointState with ``name`` and ``position`` only."""
    empty = np.array([], dtype=np.float64)
    return _T["sensor_msgs/msg/JointState"](
        header=_header(ns),
        name=list(names),
        position=np.array(list(values), dtype=np.float64),
        velocity=empty,
        effort=empty,
    )


def reference(ns: int, theta: float, omega: float, accel: float) -> Any:
    """The JointTrajectory the reference generator publishes for one step."""
    point = _T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array([theta]),
        velocities=np.array([omega]),
        accelerations=np.array([accel]),
        effort=np.array([], dtype=np.float64),
        time_from_start=_T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
    )
    return _T["trajectory_msgs/msg/JointTrajectory"](
        header=_header(ns), joint_names=[topics.OUTPUT_JOINT], points=[point]
    )


def clock(ns: int) -> Any:
    """A rosgraph_msgs/Clock at ``ns``."""
    return _T["rosgraph_msgs/msg/Clock"](clock=_time(ns))


def wrench_torque(ns: int, torque_z: float) -> Any:
    """A WrenchStamped with only ``torque.z`` (the load torque about the shaft)."""
    v3 = _T["geometry_msgs/msg/Vector3"]
    return _T["geometry_msgs/msg/WrenchStamped"](
        header=_header(ns),
        wrench=_T["geometry_msgs/msg/Wrench"](
            force=v3(x=0.0, y=0.0, z=0.0), torque=v3(x=0.0, y=0.0, z=float(torque_z))
        ),
    )


def _event_fields(node: str, event: Any, result: str) -> tuple:
    values = [("kind", event.kind), ("name", event.name), ("value", str(event.value)),
              ("t", repr(event.t)), ("result", result)]  # fmt: skip
    return 0 if result == "applied" else 1, node, event.label, values


def _report_fields(node_name: str, counts: dict[str, int]) -> tuple:
    return 0, node_name, "final", [(t, str(c)) for t, c in sorted(counts.items())]


def _status(level: int, name: str, message: str, values: list) -> Any:
    kv = _T["diagnostic_msgs/msg/KeyValue"]
    return _T[REPORT_TYPE](level=level, name=name, message=message, hardware_id="",
                           values=[kv(key=k, value=v) for k, v in values])  # fmt: skip


def event_record(ns: int, node: str, event: Any, result: str) -> Any:
    """The DiagnosticArray a node publishes when it applies a scheduled event."""
    status = _status(*_event_fields(node, event, result))
    return _T["diagnostic_msgs/msg/DiagnosticArray"](header=_header(ns), status=[status])


def report(node_name: str, counts: dict[str, int]) -> Any:
    """The publication report a node publishes when it finishes (see the recorder)."""
    return _status(*_report_fields(node_name, counts))


def serialize(msg: Any, msgtype: str) -> bytes:
    """CDR bytes of ``msg`` by rosbags (for the messages written one at a time)."""
    return bytes(jazzy_typestore().serialize_cdr(msg, msgtype))


def event_bytes(ns: int, node: str, event: Any, result: str) -> bytes:
    """:func:`event_record` serialized, without rosbags' type store."""
    return cdr.diagnostic_array(ns, *_event_fields(node, event, result))


def report_bytes(node_name: str, counts: dict[str, int]) -> bytes:
    """:func:`report` serialized, without rosbags' type store."""
    return cdr.diagnostic_status(*_report_fields(node_name, counts))


class SimBagWriter:
    """A rosbag2 writer (mcap) for the loop's topics; counts what it wrote per topic."""

    def __init__(self, path: Path, topic_types: dict[str, str]) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns = {}
        for topic, msgtype in topic_types.items():
            msgdef, rihs01 = definition(msgtype)
            self._conns[topic] = self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=rihs01
            )
        self.counts = dict.fromkeys(topic_types, 0)

    @property
    def channel_ids(self) -> dict[str, int]:
        """Topic -> the bag's connection id (what :class:`RecordStream` messages carry)."""
        return {topic: conn.id for topic, conn in self._conns.items()}

    def write_stream(self, stream: Any) -> None:
        """Write a :class:`servo_sim.recording.bag_bulk.RecordStream` in one pass and count its
        messages."""
        before = dict(self._writer.counts)
        stream.write_to(self._writer)
        for topic, conn in self._conns.items():
            self.counts[topic] += self._writer.counts[conn.id] - before.get(conn.id, 0)

    def write(self, topic: str, log_ns: int, msg: Any) -> None:
        """Serialize ``msg`` and write it at log time ``log_ns`` (simulation time)."""
        conn = self._conns[topic]
        self._writer.write(conn, log_ns, jazzy_typestore().serialize_cdr(msg, conn.msgtype))
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (writes the index and metadata)."""
        self._writer.close()

    def __enter__(self) -> SimBagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
