"""The ``reference_generator`` node: theta_d, theta_d', theta_d'' for every plant step.

Publishes a ``trajectory_msgs/JointTrajectory`` on ``/reference`` for every plant step (one
point: positions, velocities, accelerations of joint ``output_shaft``), stamped with the step,
computed analytically from the profile (never by numerical differentiation).

Look-ahead: the reference is a function of the stamp alone, and plant stamps are k times a
fixed period, so once two plant ticks (``/motor/state``) have shown the period, the tick of
step k is answered with the reference of step k + 1 (step k's went out one tick earlier). The
controller then finds step k's reference waiting when the plant's state arrives, and the
reference hop leaves the loop's critical path. Events of this node and profile changes therefore
take effect one step after they arrive; scheduled events still apply at their own step.
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult

from controllers.change_policy import ReferenceChanges, reference_from_text
from controllers.errors import USER_ERRORS
from controllers.lookahead import stamps_ahead
from controllers.reference import QUANTITIES
from motor_sim import nodes, topics
from motor_sim.ros import messages, wire
from motor_sim.ros.lockstep_node import LockstepNode
from motor_sim.ros.node_main import run_node

REFERENCE_TOPIC = topics.REFERENCE
#: Default ``lookahead_steps``: far enough ahead that the controller never waits for a reference
#: while this node sleeps ``BATCH_PAUSE`` between bursts (20 steps at 10 kHz), near enough that a
#: profile set at runtime applies within 50 ms at 1 kHz.
LOOKAHEAD_STEPS = 50
#: s between bursts of plant ticks (one wake-up per burst instead of one per step).
BATCH_PAUSE = 0.002


def _tick(data: bytes) -> tuple[int, None]:
    """The stamp of a /motor/state message's CDR bytes (the step's tick; the rest unused)."""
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
        self.declare_parameter(
            "lookahead_steps",
            LOOKAHEAD_STEPS,
            ParameterDescriptor(
                description="Steps answered ahead of the newest plant tick in a lockstep run "
                "of known duration (1 otherwise); the ticks (/motor/state) are then taken in "
                "bursts.",
                read_only=True,
                integer_range=[IntegerRange(from_value=1, to_value=100_000, step=1)],
            ),
        )
        self._duration_ns = round(self.get_parameter("duration").value * 1e9)
        self._lookahead = 1
        if self._duration_ns and not self._skip_stale:
            self._lookahead = self.get_parameter("lookahead_steps").value
            self.batch_pause = BATCH_PAUSE
        self._previous: int | None = None
        self._ahead: int | None = None
        self._published: set[int] = set()
        quantity = self.get_parameter("quantity").value
        self.changes = ReferenceChanges(
            reference_from_text(self.get_parameter("profile").value, quantity), quantity
        )
        self._msg = wire.joint_trajectory(topics.OUTPUT_JOINT)
        self.add_output(messages.JointTrajectory, REFERENCE_TOPIC, primary=True)
        self.add_raw_input("tick", messages.JointState, topics.STATE, _tick)

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """A new profile must parse (:mod:`controllers.change_policy`); it applies from the next
        step."""
        if not hasattr(self, "changes"):
            return SetParametersResult(successful=True)  # the declaration: parsed just after
        reason = self.changes.set({p.name: p.value for p in params})
        return SetParametersResult(successful=not reason, reason=reason)

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        """Publish step ``stamp_ns``'s reference unless it went out ahead, then those of the
        next ``lookahead_steps`` steps not published yet (never past ``duration``)."""
        if stamp_ns not in self._published:
            self._publish_reference(stamp_ns)
        self._published = {ns for ns in self._published if ns > stamp_ns}
        previous, self._previous = self._previous, stamp_ns
        for following in stamps_ahead(
            stamp_ns, previous, self._ahead, self._lookahead, self._duration_ns
        ):
            self._apply_events(following)
            self._publish_reference(following)
            self._published.add(following)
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
