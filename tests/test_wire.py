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


def _bundle(ns: int, frame_id: str, names: list[str], values: list[float]) -> object:
    msg = messages.JointState()
    messages.set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame_id
    msg.name = names
    msg.position = values
    return msg


@pytest.mark.parametrize("frame_id", NAMES)
@pytest.mark.parametrize("names", [[], ["s"], ["s", "u_eq", "J_hat"], NAMES])
def test_named_values_bytes_and_values(names: list[str], frame_id: str) -> None:
    values = [VALUES[i % 7] for i in range(len(names))]
    msg = _bundle(7_000_000, frame_id, names, values)
    _check(wire.named_values(names, frame_id).pack(7_000_000, *values), msg)
    got_frame, got_ns, got = wire.NamedValuesReader().read(serialize_message(msg))
    assert (got_frame, got_ns, list(got)) == (frame_id, 7_000_000, names)
    assert [_bits(v) for v in got.values()] == [_bits(v) for v in values]


def test_named_values_reader_follows_a_change_of_names() -> None:
    """The cached layout of one frame id length is only a guess: other names are re-parsed."""
    read = wire.NamedValuesReader().read
    first = serialize_message(_bundle(1, "pid", ["theta", "omega"], [1.0, 2.0]))
    second = serialize_message(_bundle(2, "smc", ["theta", "omega", "current"], [3.0, 4.0, 5.0]))
    assert read(first) == ("pid", 1, {"theta": 1.0, "omega": 2.0})
    assert read(second) == ("smc", 2, {"theta": 3.0, "omega": 4.0, "current": 5.0})
    assert read(first)[2] == {"theta": 1.0, "omega": 2.0}


def test_named_values_without_a_value_per_name_are_refused() -> None:
    msg = _bundle(1, "", ["theta", "omega"], [1.0])
    with pytest.raises(wire.WireError, match="2 names carries 1 values"):
        wire.NamedValuesReader().read(serialize_message(msg))


def test_readers_take_the_first_of_longer_sequences() -> None:
    """A trajectory of several joints and points from another publisher: the first point's."""
    msg = messages.JointTrajectory()
    messages.set_stamp(msg.header.stamp, 5)
    msg.joint_names = ["a", "output_shaft"]
    first, second = JointTrajectoryPoint(), JointTrajectoryPoint()
    first.positions, first.velocities, first.accelerations = [1.0, 2.0], [3.0, 4.0], [5.0, 6.0]
    second.positions, second.velocities, second.accelerations = [7.0], [8.0], [9.0]
    msg.points = [first, second]
    assert wire.joint_trajectory_point(serialize_message(msg)) == (5, 1.0, 3.0, 5.0)


def test_bad_bytes_are_refused() -> None:
    with pytest.raises(wire.WireError, match="little-endian"):
        wire.stamp_ns(b"\x00\x00\x00\x00" + bytes(8))
    with pytest.raises(wire.WireError, match="point"):
        wire.joint_trajectory_point(serialize_message(messages.JointTrajectory()))


def test_pack_wants_every_number() -> None:
    with pytest.raises(ValueError):
        wire.joint_state("j").pack(0, 1.0, 2.0)
