"""The ``voltage_source`` node: answers each plant state with a voltage from a time profile.

It drives the plant open loop (step, ramp, sine or sums of them, see :mod:`motor_sim.profiles`),
and stops when the plant reports that it finished.
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from motor_sim import nodes, topics
from motor_sim.change_policy import VoltageSourceChanges
from motor_sim.profiles import parse_profile_text
from motor_sim.ros import messages, wire
from motor_sim.ros.lockstep_node import LockstepNode
from motor_sim.ros.node_main import run_node


class VoltageSourceNode(LockstepNode):
    """Publishes ``profile(t)`` on the command topic for every state stamped ``t``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(nodes.VOLTAGE_SOURCE, **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.declare_parameter(
            "profile",
            "{type: constant, value: 0.0}",
            ParameterDescriptor(
                description="Terminal voltage profile in V, YAML (e.g. {type: step, final: 6.0})."
            ),
        )
        self.changes = VoltageSourceChanges(
            parse_profile_text("profile", self.get_parameter("profile").value)
        )
        self._command = messages.Vector3Stamped()
        self._command.header.frame_id = self.get_name()
        self.add_output(messages.Vector3Stamped, topics.VOLTAGE_COMMAND, primary=True)
        self.add_raw_input(
            "state", messages.JointState, topics.STATE, lambda data: (wire.stamp_ns(data), None)
        )

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """A new profile must parse and not be empty (:mod:`motor_sim.change_policy`); it applies
        from the next step."""
        if not hasattr(self, "changes"):
            return SetParametersResult(successful=True)  # the declaration: parsed just after
        reason = self.changes.set({p.name: p.value for p in params})
        return SetParametersResult(successful=not reason, reason=reason)

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        t = stamp_ns * 1e-9
        messages.set_stamp(self._command.header.stamp, stamp_ns)
        self._command.vector.x = self.changes.profile(t).value
        self.publish(topics.VOLTAGE_COMMAND, self._command)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``voltage_source``."""
    return run_node(
        nodes.VOLTAGE_SOURCE, VoltageSourceNode, lambda node: node.spin_until_finished(), args
    )


if __name__ == "__main__":
    sys.exit(main())
