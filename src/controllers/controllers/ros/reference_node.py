"""The ``reference_generator`` node: theta_d, theta_d', theta_d'' for every plant step.

Publishes a ``trajectory_msgs/JointTrajectory`` on ``/reference`` for every plant step (one
point: positions, velocities, accelerations of joint ``output_shaft``), stamped with the step,
computed analytically from the profile (never by numerical differentiation).

Look-ahead: the reference is a function of the stamp alone, and plant stamps are k times a
fixed period, so once two ``/clock`` ticks have shown the period, the tick of step k is answered
with the reference of step k + 1 (step k's went out one tick earlier). The controller then
finds step k's reference waiting when the plant's state arrives, and the reference hop leaves
the loop's critical path. Events of this node and profile changes therefore take effect one
step after they arrive; scheduled events still apply at their own step.
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from controllers.change_policy import ReferenceChanges, reference_from_text
from controllers.errors import USER_ERRORS
from controllers.reference import QUANTITIES
from motor_sim import nodes, topics
from motor_sim.ros import messages, wire
from motor_sim.ros.lockstep_node import LockstepNode
from motor_sim.ros.node_main import run_node

REFERENCE_TOPIC = topics.REFERENCE


def _tick(data: bytes) -> tuple[int, None]:
    """The stamp of a /clock message's CDR bytes (the tick carries nothing else)."""
    return wire.stamp_ns(data), None


class ReferenceNode(LockstepNode):
    """Publishes the reference of every step on ``/reference``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(nodes.REFERENCE, **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.declare_parameter(
            "quantity",
            "theta",
            ParameterDescriptor(
                description=f"What the profile describes: one of {', '.join(QUANTITIES)}.",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "profile",
            "{type: constant, value: 0.0}",
            ParameterDescriptor(
                description="Reference profile (rad or rad/s), YAML, e.g. "
                "{type: sine, amplitude: 1.0, angular_frequency: 1.0}."
            ),
        )
        self.declare_parameter(
            "duration",
            0.0,
            ParameterDescriptor(
                description="Simulated time of the run (s): no reference is published ahead "
                "beyond it. 0: the run ends when stopped (one reference ahead is then published "
                "past the last step).",
                read_only=True,
            ),
        )
        self._duration_ns = round(self.get_parameter("duration").value * 1e9)
        self._previous: int | None = None
        self._ahead: int | None = None
        quantity = self.get_parameter("quantity").value
        self.changes = ReferenceChanges(
            reference_from_text(self.get_parameter("profile").value, quantity), quantity
        )
        self._msg = wire.joint_trajectory(topics.OUTPUT_JOINT)
        self.add_output(messages.JointTrajectory, REFERENCE_TOPIC, primary=True)
        self.add_raw_input("clock", messages.Clock, topics.CLOCK, _tick)

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """A new profile must parse (:mod:`controllers.change_policy`); it applies from the next
        step."""
        if not hasattr(self, "changes"):
            return SetParametersResult(successful=True)  # the declaration: parsed just after
        reason = self.changes.set({p.name: p.value for p in params})
        return SetParametersResult(successful=not reason, reason=reason)

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        """Publish step ``stamp_ns``'s reference unless it went out ahead, then the next one."""
        if stamp_ns != self._ahead:
            self._publish_reference(stamp_ns)
        previous, self._previous = self._previous, stamp_ns
        if previous is None or stamp_ns <= previous:
            return
        following = 2 * stamp_ns - previous
        if self._duration_ns and following - (stamp_ns - previous) // 2 > self._duration_ns:
            return
        self._apply_events(following)
        self._publish_reference(following)
        self._ahead = following

    def _publish_reference(self, stamp_ns: int) -> None:
        ref = self.changes.generator(stamp_ns * 1e-9)
        self.publish(REFERENCE_TOPIC, self._msg.pack(stamp_ns, ref.theta, ref.omega, ref.accel))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``reference_generator``."""
    return run_node(
        nodes.REFERENCE, ReferenceNode, lambda n: n.spin_until_finished(), args, USER_ERRORS
    )


if __name__ == "__main__":
    sys.exit(main())
