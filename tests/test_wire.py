"""motor_sim.ros.wire packs the bytes rosbags serializes and reads what rclpy serializes."""

from __future__ import annotations

import math
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from trajectory_msgs.msg import JointTrajectoryPoint

from motor_sim.ros import messages, wire

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# stamps at the edges of builtin_interfaces/Time, values that a float round trip would alter
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901, (2**31 - 1) * 10**9 + 999_999_999]
VALUES = [0.1, -0.0, math.pi, 5e-324, -1.7976931348623157e308, math.inf, -math.inf]
# names of every length mod 8, so each padding path of the layout is taken
NAMES = ["", "a", "ab", "abc", "abcd", "output_shaft", "arsmc_controller", "sliding_s_x"]


def _check(packed: bytes, msg: object) -> None:
    """``packed`` is ``msg``: rclpy reads it back equal, and rosbags (which checks the size and
    writes zero padding) reads and re-serializes it to the same bytes. rclpy's own bytes cannot
    be compared directly: it leaves padding and a tail uninitialised."""
    assert deserialize_message(packed, type(msg)) == msg
    msgtype = type(msg).__module__.split(".")[0] + "/msg/" + type(msg).__name__
    assert bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(packed, msgtype), msgtype)) == (
        packed
    )


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _joint_state(ns: int, name: str, values: tuple[float, float, float]) -> object:
    msg = messages.JointState()
    messages.set_stamp(msg.header.stamp, ns)
    msg.name = [name]
    msg.position, msg.velocity, msg.effort = [values[0]], [values[1]], [values[2]]
    return msg


@pytest.mark.parametrize("ns", STAMPS)
@pytest.mark.parametrize("name", NAMES)
def test_joint_state_bytes_and_values(ns: int, name: str) -> None:
    values = (VALUES[ns % 7], VALUES[(ns + 3) % 7], -2.5)
    msg = _joint_state(ns, name, values)
    packed = wire.joint_state(name).pack(ns, *values)
    _check(packed, msg)
    got_ns, theta, omega = wire.joint_state_values(serialize_message(msg))
    assert (got_ns, _bits(theta), _bits(omega)) == (ns, _bits(values[0]), _bits(values[1]))


@pytest.mark.parametrize("ns", STAMPS)
@pytest.mark.parametrize("frame_id", NAMES)
def test_vector3_stamped_bytes_and_values(ns: int, frame_id: str) -> None:
    x = VALUES[ns % 7]
    msg = messages.Vector3Stamped()
    messages.set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame_id
    msg.vector.x = x
    packed = wire.vector3_stamped(frame_id).pack(ns, x)
    _check(packed, msg)
    source, got_ns, got_x = wire.vector3_frame_x(serialize_message(msg))
    assert (source, got_ns, _bits(got_x)) == (frame_id, ns, _bits(x))
    assert wire.vector3_x(packed)[0] == ns


@pytest.mark.parametrize("ns", STAMPS)
def test_clock_bytes(ns: int) -> None:
    msg = messages.Clock()
    messages.set_stamp(msg.clock, ns)
    packed = wire.clock().pack(ns)
    _check(packed, msg)
    assert wire.stamp_ns(serialize_message(msg)) == ns


@pytest.mark.parametrize("ns", STAMPS)
@pytest.mark.parametrize("joint", NAMES)
def test_joint_trajectory_bytes_and_values(ns: int, joint: str) -> None:
    values = (VALUES[ns % 7], 1.0, VALUES[(ns + 1) % 7])
    msg = messages.JointTrajectory()
    messages.set_stamp(msg.header.stamp, ns)
    msg.joint_names = [joint]
    point = JointTrajectoryPoint()
    point.positions, point.velocities, point.accelerations = ([v] for v in values)
    msg.points = [point]
    packed = wire.joint_trajectory(joint).pack(ns, *values)
    _check(packed, msg)
    got = wire.joint_trajectory_point(serialize_message(msg))
    assert got[0] == ns
    assert [_bits(v) for v in got[1:]] == [_bits(v) for v in values]


@pytest.mark.parametrize("names", [["s"], ["s", "u_eq", "J_hat"], NAMES])
def test_named_values_bytes(names: list[str]) -> None:
    values = [float(i) - 0.5 for i in range(len(names))]
    msg = messages.JointState()
    messages.set_stamp(msg.header.stamp, 7_000_000)
    msg.name = names
    msg.position = values
    _check(wire.named_values(names).pack(7_000_000, *values), msg)


def test_readers_take_the_first_of_longer_sequences() -> None:
    """A JointState of several joints from another publisher: the first joint's values."""
    msg = messages.JointState()
    messages.set_stamp(msg.header.stamp, 5)
    msg.name = ["a", "output_shaft"]
    msg.position, msg.velocity = [1.0, 2.0], [3.0, 4.0]
    assert wire.joint_state_values(serialize_message(msg)) == (5, 1.0, 3.0)


def test_bad_bytes_are_refused() -> None:
    with pytest.raises(wire.WireError, match="little-endian"):
        wire.stamp_ns(b"\x00\x00\x00\x00" + bytes(8))
    empty = messages.JointState()
    with pytest.raises(wire.WireError, match="position"):
        wire.joint_state_values(serialize_message(empty))
    with pytest.raises(wire.WireError, match="point"):
        wire.joint_trajectory_point(serialize_message(messages.JointTrajectory()))


def test_pack_wants_every_number() -> None:
    with pytest.raises(ValueError):
        wire.joint_state("j").pack(0, 1.0, 2.0)
