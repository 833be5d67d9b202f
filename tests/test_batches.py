"""Batches of per-step bundles (motor_sim.ros.batches): the bytes rclpy and rosbags read, the rows
and stamps back bit for bit, and the per-step messages the recorder makes from them equal to the
ones the nodes publish."""

from __future__ import annotations

import math
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore

from motor_sim import topics
from motor_sim.ros import messages, wire
from motor_sim.ros.batches import MAX_STAMP_NS, RowBatch, RowsPacker, batch_topic, read_rows

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NAMES = ("theta", "omega", "torque", "voltage")
ODD = [0.1, -0.0, math.pi, 5e-324, -1.7976931348623157e308, math.inf, -math.inf, math.nan]


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def _rows(n: int) -> tuple[list[int], list[list[float]]]:
    stamps = [k * 1_000_000 + 7 for k in range(n)]
    rows = [[ODD[(k + i) % len(ODD)] for i in range(len(NAMES))] for k in range(n)]
    return stamps, rows


@pytest.mark.parametrize("frame_id", ["", "a", "arsmc_controller"])
@pytest.mark.parametrize("n", [1, 2, 20])
def test_batch_bytes_are_a_joint_state_rclpy_and_rosbags_read(frame_id: str, n: int) -> None:
    stamps, rows = _rows(n)
    data = RowsPacker(NAMES, frame_id).pack(stamps, rows)
    msg = deserialize_message(data, messages.JointState)
    assert msg.header.frame_id == frame_id
    assert messages.stamp_ns(msg.header.stamp) == stamps[-1]
    assert list(msg.name) == list(NAMES)
    assert _bits(msg.position) == _bits(v for row in rows for v in row)
    assert list(msg.velocity) == [] and [int(s) for s in msg.effort] == stamps
    msgtype = topics.MESSAGE_TYPES[topics.STATE]
    again = TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, msgtype), msgtype)
    assert bytes(again) == data
    got_frame, names, got_stamps, got_rows = read_rows(serialize_message(msg))
    assert (got_frame, names, got_stamps) == (frame_id, NAMES, stamps)
    assert [_bits(r) for r in got_rows] == [_bits(r) for r in rows]


def test_rows_make_the_per_step_messages_byte_for_byte() -> None:
    """What the recorder writes from a batch row is what the node publishes for that step."""
    stamps, rows = _rows(5)
    per_step = wire.named_values(NAMES, "pid_controller")
    frame, names, got_stamps, got_rows = read_rows(
        RowsPacker(NAMES, "pid_controller").pack(stamps, rows)
    )
    remake = wire.named_values(names, frame).pack
    remade = [remake(ns, *row) for ns, row in zip(got_stamps, got_rows, strict=True)]
    assert remade == [per_step.pack(ns, *row) for ns, row in zip(stamps, rows, strict=True)]


def test_row_batch_hands_out_full_batches_frame_changes_and_the_rest() -> None:
    batch = RowBatch(NAMES, steps=3)
    out = [b for k in range(7) for b in batch.add(k, [float(k)] * 4, "pid" if k < 5 else "smc")]
    last = batch.flush()
    assert batch.flush() is None
    got = [read_rows(b) for b in [*out, last]]
    assert [(frame, stamps) for frame, _, stamps, _ in got] == [
        ("pid", [0, 1, 2]),
        ("pid", [3, 4]),  # the source changed at step 5
        ("smc", [5, 6]),
    ]


def test_bad_batches_are_refused() -> None:
    packer = RowsPacker(NAMES)
    with pytest.raises(wire.WireError, match="stamps outside"):
        packer.pack([MAX_STAMP_NS], [[0.0] * 4])
    with pytest.raises(wire.WireError, match="1 stamps for 2 rows"):
        packer.pack([0], [[0.0] * 4, [0.0] * 4])
    with pytest.raises(wire.WireError, match="rows of 4 values"):
        packer.pack([0], [[0.0] * 3])
    msg = messages.JointState(name=list(NAMES), position=[1.0, 2.0], effort=[0.0])
    with pytest.raises(wire.WireError, match="carries 2 values of 4"):
        read_rows(serialize_message(msg))


def test_batch_topic_name() -> None:
    assert batch_topic(topics.STATE) == "/motor/state/batch"
