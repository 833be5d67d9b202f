"""One node shell hosting a control law: pid, smc, arsmc, lti, bond_graph and custom controllers
(a user's law named by the ``law`` and ``law_path`` parameters, :mod:`controllers.custom`).

For every plant step it waits for the plant's ``/motor/state`` (angle, speed and the
tachogenerator voltage in one message) and the reference stamped with that step, runs the law,
and publishes the voltage command stamped with the same step (``header.frame_id`` = this node,
so the plant can pick the active controller), then the law's internal signals of that step in
one message on ``/<node>/signals`` to its subscribers, and ``BATCH_STEPS`` steps of them at a
time on ``/<node>/signals/batch`` for the recorder (and, with ``signal_topics``, each on
``/<node>/<signal>`` as well)."""

from __future__ import annotations

import math
import sys
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from controllers import custom
from controllers.base import Measurement, Reference
from controllers.change_policy import GainChanges
from controllers.errors import USER_ERRORS, ControllerConfigError
from controllers.registry import (
    default_gains,
    default_signals,
    gain_descriptions,
    gain_ranges,
    gains_from_parameters,
    law_kind,
    signal_names,
)
from motor_sim import nodes, topics
from motor_sim.ros import backpressure, messages, wire
from motor_sim.ros.batches import RowBatch, batch_topic
from motor_sim.ros.lockstep_node import LockstepNode
from motor_sim.ros.node_main import run_node

REFERENCE_TOPIC = topics.REFERENCE


def _gain_descriptor(name: str, default: Any, text: str, ranges: dict) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text)
    if isinstance(default, float) and name in ranges:
        low, high = ranges[name]
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    return d


def _reference(data: bytes) -> tuple[int, Reference]:
    """Stamp and reference of a /reference message's CDR bytes (its first point)."""
    ns, theta, omega, accel = wire.joint_trajectory_point(data)
    return ns, Reference(theta=theta, omega=omega, accel=accel)


class ControllerNode(LockstepNode):
    """Adapts a :class:`controllers.base.ControlLaw` to the plant's topics and parameters."""

    def __init__(self, kind: str, **kwargs: Any) -> None:
        super().__init__(nodes.controller(kind), **kwargs)
        self.kind = kind
        self._declared = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        identity = {}
        if kind == custom.CUSTOM:  # the law's class first: it says which gains to declare
            for name, text in custom.IDENTITY_TEXTS.items():
                described = ParameterDescriptor(description=text)
                identity[name] = self.declare_parameter(name, "", described).value
        law_cls, _ = law_kind(kind, identity)
        defaults = default_gains(kind, identity)
        self._gain_names = list(defaults)
        texts = gain_descriptions(kind, identity)
        ranges = gain_ranges(kind, identity)
        for name, default in defaults.items():
            if name not in identity:
                descriptor = _gain_descriptor(name, default, texts.get(name, ""), ranges)
                self.declare_parameter(name, default, descriptor)
        self.law = law_cls(gains_from_parameters(kind, self._gain_values()))
        self.declare_parameter(
            "signals",
            list(default_signals(kind, self._gain_values()).values()),
            ParameterDescriptor(
                description="Internal signals to publish, all in one message per step on "
                "/<node>/signals.",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "signal_topics",
            False,
            ParameterDescriptor(
                description="Also publish each signal as geometry_msgs/Vector3Stamped on "
                "/<node>/<signal> (one message per signal and step: slower).",
                read_only=True,
            ),
        )
        self._declared = True
        self.changes = GainChanges(kind, self.law, self._gain_values())
        wanted = set(self.get_parameter("signals").value)
        names = signal_names(self.law)
        unknown = wanted - set(names.values())
        if unknown:
            unknown_name = sorted(unknown)[0]
            raise ControllerConfigError(f"signals: unknown signal {unknown_name!r} for {kind}")
        self._signals = [(s, name) for s, name in names.items() if name in wanted]
        self._command = wire.vector3_stamped(self.get_name())
        self.add_output(messages.Vector3Stamped, topics.VOLTAGE_COMMAND, primary=True)
        self._bundle_topic = topics.controller_signals(self.get_name())
        self._bundle = wire.named_values([name for _, name in self._signals])
        self._bundle_rows = RowBatch([name for _, name in self._signals])
        self._bundle_pub = None
        if self._signals:
            # The recorder takes the signals in rows (motor_sim.ros.batches); the per-step
            # bundle goes on the wire only to its subscribers (a live view, a bridge).
            self._bundle_pub = self.add_output(
                messages.JointState, self._bundle_topic, recorder=False
            )
            self.add_output(messages.JointState, batch_topic(self._bundle_topic), observed=False)
        self._signal_msg = messages.Vector3Stamped()
        self._signal_topics = {}
        if self.get_parameter("signal_topics").value:
            for signal, name in self._signals:
                topic = f"/{self.get_name()}/{name}"
                self._signal_topics[signal] = topic
                self.add_output(messages.Vector3Stamped, topic)
        # The inputs arrive as CDR bytes and the command leaves as bytes (motor_sim.ros.wire):
        # the state -> command hop is the loop's critical path, and no rclpy message is built.
        read_state = wire.NamedValuesReader().read
        self.add_raw_input(
            "state", messages.JointState, topics.STATE, lambda data: read_state(data)[1:]
        )
        self.add_raw_input("reference", messages.JointTrajectory, REFERENCE_TOPIC, _reference)

    def end_outputs(self) -> None:
        """The signals' last, partly filled batch."""
        batch = self._bundle_rows.flush()
        if batch is not None:
            self.publish(batch_topic(self._bundle_topic), batch)

    def _gain_values(self) -> dict[str, Any]:
        return {p.name: p.value for p in self.get_parameters(self._gain_names)}

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate the gains as a whole (:mod:`controllers.change_policy`); on success they
        apply from the next step."""
        if not self._declared:
            return SetParametersResult(successful=True)
        reason = self.changes.set({p.name: p.value for p in params})
        return SetParametersResult(successful=not reason, reason=reason)

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        state = inputs["state"]
        measurement = Measurement(
            theta=state["theta"],
            omega=state["omega"],
            tach_voltage=state.get("tach_voltage", math.nan),
        )
        u = self.law.update(stamp_ns * 1e-9, measurement, inputs["reference"])
        self.publish(topics.VOLTAGE_COMMAND, self._command.pack(stamp_ns, u))
        if not self._signals:
            return
        values = self.law.signals
        row = [values[signal] for signal, _ in self._signals]
        self.counts[self._bundle_topic] += 1  # in the bag either way, from the rows
        if self._bundle_pub.get_subscription_count():
            backpressure.publish(self._bundle_pub, self._bundle.pack(stamp_ns, *row))
        for batch in self._bundle_rows.add(stamp_ns, row):
            self.publish(batch_topic(self._bundle_topic), batch)
        msg = self._signal_msg
        messages.set_stamp(msg.header.stamp, stamp_ns)
        for signal, topic in self._signal_topics.items():
            msg.vector.x = values[signal]
            self.publish(topic, msg)


def _main(kind: str, args: list[str] | None) -> int:
    return run_node(
        nodes.controller(kind),
        lambda: ControllerNode(kind),
        lambda node: node.spin_until_finished(),
        args,
        USER_ERRORS,
    )


def pid_main(args: list[str] | None = None) -> int:
    """Entry point of ``pid_controller``."""
    return _main("pid", args)


def smc_main(args: list[str] | None = None) -> int:
    """Entry point of ``smc_controller``."""
    return _main("smc", args)


def arsmc_main(args: list[str] | None = None) -> int:
    """Entry point of ``arsmc_controller``."""
    return _main("arsmc", args)


def lti_main(args: list[str] | None = None) -> int:
    """Entry point of ``lti_controller`` (a python-control LTI controller, controllers.lti)."""
    return _main("lti", args)


def bond_graph_main(args: list[str] | None = None) -> int:
    """Entry point of ``bond_graph_controller``: a controller model file run as the law."""
    return _main("bond_graph", args)


def custom_main(args: list[str] | None = None) -> int:
    """Entry point of ``custom_controller``: a user's law, ``law:=module:ClassName``."""
    return _main(custom.CUSTOM, args)


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1], [sys.argv[0], *sys.argv[2:]]))
