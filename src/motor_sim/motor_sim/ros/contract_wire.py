"""The plant's contract topics as CDR bytes, made from one step's state values.

The plant packs them when a contract topic has a subscriber; the recorder packs the same bytes
from ``/motor/state`` for the bag. Both use this class, so the bag holds what the plant would
have published (``tests/test_contract_wire.py`` checks the bytes against rclpy and rosbags).
"""

from __future__ import annotations

from collections.abc import Mapping

from motor_sim import topics
from motor_sim.ros import wire


class ContractBytes:
    """Packs /clock, /joint_states, /motor/tach_voltage, /motor/voltage and /motor/current."""

    def __init__(self) -> None:
        self._joint = wire.joint_state(topics.OUTPUT_JOINT)
        self._clock = wire.clock()
        self._scalar = wire.vector3_stamped("")
        self._voltage: dict[str, wire.Packer] = {"": self._scalar}

    def pack(self, topic: str, source: str, stamp_ns: int, values: Mapping[str, float]) -> bytes:
        """``topic``'s message of the step stamped ``stamp_ns`` with state ``values`` (named as
        in :data:`motor_sim.topics.STATE_FIELDS`); ``source`` names the applied command's node
        in /motor/voltage's frame id."""
        if topic == topics.JOINT_STATES:
            return self._joint.pack(stamp_ns, values["theta"], values["omega"], values["torque"])
        if topic == topics.CLOCK:
            return self._clock.pack(stamp_ns)
        if topic == topics.VOLTAGE:
            packer = self._voltage.get(source)
            if packer is None:
                packer = self._voltage[source] = wire.vector3_stamped(source)
            return packer.pack(stamp_ns, values["voltage"])
        if topic == topics.TACH_VOLTAGE:
            return self._scalar.pack(stamp_ns, values["tach_voltage"])
        if topic == topics.CURRENT:
            return self._scalar.pack(stamp_ns, values["current"])
        raise KeyError(f"{topic} is not carried by {topics.STATE}")
