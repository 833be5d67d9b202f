"""The contract topics the recorder writes from /motor/state are the messages the plant would
publish: rclpy and rosbags read the same values from them, and both ways of making them agree."""

from __future__ import annotations

import pytest
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore

from motor_sim import topics
from motor_sim.ros import messages, wire
from motor_sim.ros.contract_wire import ContractBytes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STATE = {
    "theta": 1.25,
    "omega": -3.5e-7,
    "torque": 0.0123,
    "tach_voltage": 0.1 + 0.2,
    "voltage": -12.0,
    "current": 5e-324,
}


def _expected(topic: str, source: str, ns: int) -> object:
    """The message of ``topic`` built field by field with rclpy's classes."""
    if topic == topics.CLOCK:
        msg = messages.Clock()
        messages.set_stamp(msg.clock, ns)
        return msg
    if topic == topics.JOINT_STATES:
        msg = messages.JointState()
        messages.set_stamp(msg.header.stamp, ns)
        msg.name = [topics.OUTPUT_JOINT]
        msg.position, msg.velocity = [STATE["theta"]], [STATE["omega"]]
        msg.effort = [STATE["torque"]]
        return msg
    msg = messages.Vector3Stamped()
    messages.set_stamp(msg.header.stamp, ns)
    name = {topics.VOLTAGE: "voltage", topics.TACH_VOLTAGE: "tach_voltage"}.get(topic, "current")
    msg.header.frame_id = source if topic == topics.VOLTAGE else ""
    msg.vector.x = STATE[name]
    return msg


@pytest.mark.parametrize("source", ["", "arsmc_controller", "pid"])
@pytest.mark.parametrize("topic", topics.DERIVED_FROM_STATE)
def test_derived_bytes_are_the_plants_messages(topic: str, source: str) -> None:
    """From the state bundle's bytes, as the recorder sees them, to the contract message."""
    ns = 12_345_678_901
    bundle = wire.named_values(topics.STATE_FIELDS, source).pack(ns, *STATE.values())
    got_source, got_ns, values = wire.NamedValuesReader().read(bundle)
    assert (got_source, got_ns, values) == (source, ns, STATE)
    packed = ContractBytes().pack(topic, got_source, got_ns, values)
    expected = _expected(topic, source, ns)
    assert deserialize_message(packed, type(expected)) == expected
    msgtype = topics.MESSAGE_TYPES[topic]
    reserialized = TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(packed, msgtype), msgtype)
    assert bytes(reserialized) == packed


def test_a_topic_the_state_does_not_carry_is_refused() -> None:
    with pytest.raises(KeyError, match="/reference"):
        ContractBytes().pack(topics.REFERENCE, "", 0, STATE)
