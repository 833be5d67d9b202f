"""The ``voltage_source`` node: answers each plant state with a voltage from a time profile.

It drives the plant open loop (step, ramp, sine or sums of them, see :mod:`motor_sim.profiles`),
optionally with a load-torque profile, and stops when the plant reports that it finished.
"""

from __future__ import annotations

import sys
from typing import Any

import yaml
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from motor_sim import topics
from motor_sim.profiles import ProfileError, parse_profile
from motor_sim.ros import messages
from motor_sim.ros.lockstep_node import LockstepNode
from motor_sim.ros.node_main import run_node


def parse_profile_parameter(name: str, text: str) -> Any:
    """A profile from a YAML string parameter, or None for an empty string."""
    if not text.strip():
        return None
    try:
        spec = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ProfileError(f"{name}: not valid YAML ({err})") from err
    return parse_profile(spec, name)


class VoltageSourceNode(LockstepNode):
    """Publishes ``profile(t)`` on the command topic for every state stamped ``t``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("voltage_source", **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.declare_parameter(
            "profile",
            "{type: constant, value: 0.0}",
            ParameterDescriptor(
                description="Terminal voltage profile in V, YAML (e.g. {type: step, final: 6.0})."
            ),
        )
        self.declare_parameter(
            "load_torque_profile",
            "",
            ParameterDescriptor(
                description="Load torque profile in N m (positive opposes rotation); "
                "empty for none."
            ),
        )
        self.profile = parse_profile_parameter("profile", self.get_parameter("profile").value)
        self.load_profile = parse_profile_parameter(
            "load_torque_profile", self.get_parameter("load_torque_profile").value
        )
        self._command = messages.Vector3Stamped()
        self._command.header.frame_id = self.get_name()
        self._load = messages.WrenchStamped()
        if self.load_profile is not None:
            self.add_output(messages.WrenchStamped, topics.LOAD_TORQUE)
        self.add_output(messages.Vector3Stamped, topics.VOLTAGE_COMMAND)
        self.add_input(
            "state",
            messages.JointState,
            topics.JOINT_STATES,
            extract=lambda m: None,
            stamp=lambda m: m.header.stamp,
        )

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Accept a new profile only if it parses; it applies from the next step."""
        parsed = {}
        for p in params:
            if p.name in ("profile", "load_torque_profile"):
                try:
                    parsed[p.name] = parse_profile_parameter(p.name, p.value)
                except ProfileError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        if "profile" in parsed and hasattr(self, "profile"):
            self.profile = parsed["profile"] or self.profile
        return SetParametersResult(successful=True)

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        t = stamp_ns * 1e-9
        if self.load_profile is not None:
            messages.set_stamp(self._load.header.stamp, stamp_ns)
            self._load.wrench.torque.z = self.load_profile(t).value
            self.publish(topics.LOAD_TORQUE, self._load)
        messages.set_stamp(self._command.header.stamp, stamp_ns)
        self._command.vector.x = self.profile(t).value
        self.publish(topics.VOLTAGE_COMMAND, self._command)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``voltage_source``."""
    return run_node(
        "voltage_source", lambda: VoltageSourceNode(), lambda node: node.spin_until_finished(), args
    )


if __name__ == "__main__":
    sys.exit(main())
