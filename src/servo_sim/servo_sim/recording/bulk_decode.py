"""A topic's CDR messages decoded all at once with numpy, when they share one layout.

Messages of one topic whose strings and sequence lengths are the same (every topic servo-sim
records) differ only in their numbers, at fixed offsets. The first message, decoded by rosbags,
gives that layout (a :class:`~servo_sim.recording.cdr_bulk.Layout` with every number named);
when every message has its size and the same bytes everywhere else, the numbers are read as
numpy columns: the very values rosbags gives message by message, about 30x sooner. Any other
topic gets None and is decoded message by message (``tests/test_bulk_decode.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from servo_sim.recording import cdr_bulk

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
JOINT_SEQUENCES = ("position", "velocity", "effort")
POINT_SEQUENCES = ("positions", "velocities", "accelerations", "effort")


def layout_of(msgtype: str, msg: Any) -> cdr_bulk.Layout | None:
    """The layout of messages shaped like ``msg`` (rosbags' decoding of one), every number
    named; None for a type decoded message by message."""
    if msgtype == CLOCK_TYPE:
        return cdr_bulk.Layout().stamp()
    if msgtype not in (VECTOR3_STAMPED, WRENCH_STAMPED, JOINT_STATE, JOINT_TRAJECTORY):
        return None
    layout = cdr_bulk.header(cdr_bulk.Layout(), msg.header.frame_id)
    if msgtype == VECTOR3_STAMPED:
        return layout.f64("x").f64("y").f64("z")
    if msgtype == WRENCH_STAMPED:
        for name in ("force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z"):
            layout.f64(name)
        return layout
    if msgtype == JOINT_STATE:
        layout.strings(list(msg.name))
        for seq in JOINT_SEQUENCES:
            layout.f64s(_numbered(seq, len(getattr(msg, seq))))
        return layout
    layout.strings(list(msg.joint_names)).u32(None, len(msg.points))
    for k, point in enumerate(msg.points):
        for seq in POINT_SEQUENCES:
            layout.f64s(_numbered(f"points.{k}.{seq}", len(getattr(point, seq))))
        layout.i32(f"points.{k}.sec").u32(f"points.{k}.nanosec")
    return layout


def _numbered(prefix: str, n: int) -> list[str | None]:
    return [f"{prefix}.{i}" for i in range(n)]


def columns(layout: cdr_bulk.Layout, payloads: Sequence[bytes]) -> dict[str, np.ndarray] | None:
    """Each named number of ``payloads`` as a column, or None unless every payload is the
    layout's template with only its numbers changed (same size, same bytes elsewhere)."""
    size = layout.size
    if any(len(p) != size for p in payloads):
        return None
    rows = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size)
    template = layout.fill(1, {name: np.zeros(1) for name in layout.fields})[0]
    constant = np.ones(size, dtype=bool)
    for offset, dtype in layout.fields.values():
        constant[offset : offset + np.dtype(dtype).itemsize] = False
    if not (rows[:, constant] == template[constant]).all():
        return None
    out = {}
    for name, (offset, dtype) in layout.fields.items():
        width = np.dtype(dtype).itemsize
        out[name] = np.ascontiguousarray(rows[:, offset : offset + width]).view(dtype).ravel()
    return out


def stamp_ns(cols: dict[str, np.ndarray], prefix: str = "") -> np.ndarray:
    """int64 nanoseconds of the ``sec``/``nanosec`` columns."""
    sec = cols[prefix + "sec"].astype(np.int64)
    return sec * 1_000_000_000 + cols[prefix + "nanosec"].astype(np.int64)
