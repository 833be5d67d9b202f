"""The ``voltage_source`` node: answers each plant state with a voltage from a time profile.

It drives the plant open loop (step, ramp, sine or sums of them, see :mod:`motor_sim.profiles`),
optionally with a load-torque profile, and stops when the plant reports that it finished.
"""

from __future__ import annotations

import sys

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from motor_sim import topics
from motor_sim.profiles import ProfileError, parse_profile
from motor_sim.ros import messages, qos
from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, make_report, parse_report


def parse_profile_parameter(name: str, text: str):
    """A profile from a YAML string parameter, or None for an empty string."""
    if not text.strip():
        return None
    try:
        spec = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ProfileError(f"{name}: not valid YAML ({err})") from err
    return parse_profile(spec, name)


class VoltageSourceNode(Node):
    """Publishes ``profile(t)`` on the command topic for every state stamped ``t``."""

    def __init__(self, **kwargs) -> None:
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
        self.declare_parameter(
            "plant_node",
            "motor_sim",
            ParameterDescriptor(
                description="Name of the plant node whose final report ends this node."
            ),
        )
        self.profile = parse_profile_parameter("profile", self.get_parameter("profile").value)
        self.load_profile = parse_profile_parameter(
            "load_torque_profile", self.get_parameter("load_torque_profile").value
        )
        self.declare_parameter(
            "wait_for_subscribers",
            0,
            ParameterDescriptor(
                description="Hold commands until the command topic has this many matched "
                "subscribers (the plant and the recorder)."
            ),
        )
        self._plant_node = self.get_parameter("plant_node").value
        self._wanted = self.get_parameter("wait_for_subscribers").value
        self._pending: list[int] = []
        self._pub_command = self.create_publisher(
            messages.Vector3Stamped, topics.VOLTAGE_COMMAND, qos.LOCKSTEP
        )
        self._pub_load = self.create_publisher(
            messages.WrenchStamped, topics.LOAD_TORQUE, qos.LOCKSTEP
        )
        self._pub_report = self.create_publisher(
            messages.DiagnosticStatus, REPORT_TOPIC, REPORT_QOS
        )
        self.create_subscription(
            messages.JointState, topics.JOINT_STATES, self._on_state, qos.LOCKSTEP
        )
        self.create_subscription(
            messages.DiagnosticStatus, REPORT_TOPIC, self._on_report, REPORT_QOS
        )
        self._command = messages.Vector3Stamped()
        self._load = messages.WrenchStamped()
        self.counts = {topics.VOLTAGE_COMMAND: 0}
        if self.load_profile is not None:
            self.counts[topics.LOAD_TORQUE] = 0
        self.finished = False

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name in ("profile", "load_torque_profile"):
                try:
                    parse_profile_parameter(p.name, p.value)
                except ProfileError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        if getattr(self, "profile", None) is not None:
            for p in params:
                if p.name == "profile":
                    self.profile = parse_profile_parameter(p.name, p.value) or self.profile
        return SetParametersResult(successful=True)

    def _on_state(self, msg) -> None:
        self._pending.append(messages.stamp_ns(msg.header.stamp))
        if self.ready():
            self.flush()

    def ready(self) -> bool:
        """Whether the command topic reached the expected number of matched subscribers."""
        return self._pub_command.get_subscription_count() >= self._wanted

    def flush(self) -> None:
        """Answer every state received so far, in order."""
        for ns in self._pending:
            self._answer(ns)
        self._pending.clear()

    def _answer(self, ns: int) -> None:
        t = ns * 1e-9
        if self.load_profile is not None:
            messages.set_stamp(self._load.header.stamp, ns)
            self._load.wrench.torque.z = self.load_profile(t).value
            self._pub_load.publish(self._load)
            self.counts[topics.LOAD_TORQUE] += 1
        messages.set_stamp(self._command.header.stamp, ns)
        self._command.vector.x = self.profile(t).value
        self._pub_command.publish(self._command)
        self.counts[topics.VOLTAGE_COMMAND] += 1

    def _on_report(self, msg) -> None:
        name, _ = parse_report(msg)
        if name == self._plant_node and not self.finished:
            self.finished = True
            self._pub_report.publish(make_report(self.get_name(), self.counts))
            for pub in (self._pub_command, self._pub_load, self._pub_report):
                pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``voltage_source``."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = VoltageSourceNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.finished:
            executor.spin_once(timeout_sec=0.01)
            if node._pending and node.ready():
                node.flush()
    except ProfileError as err:
        print(f"voltage_source: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
