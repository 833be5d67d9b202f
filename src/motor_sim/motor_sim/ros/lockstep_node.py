"""Base of the nodes that answer every plant step (voltage source, reference, controllers).

Such a node collects, per step stamp, the inputs it needs from several topics, and answers the
step once all have arrived, in stamp order. It holds its answers until its outputs are matched
(so the recorder sees the first one), and when the plant reports that it finished, it publishes
its own publication report and stops.

In a realtime run the plant does not wait and applies the latest command it received, so an
answer to an older step only adds delay: with ``skip_stale_steps`` the node answers the newest
complete step and drops the older ones, and after the plant's report it stops once the
remaining steps are answered or ``STALE_GRACE`` seconds passed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node

from motor_sim import nodes, topics
from motor_sim.events import Schedule, from_parameter
from motor_sim.ros import backpressure, messages, qos
from motor_sim.ros.backpressure import ACK_TIMEOUT, wait_for_acks, warn_unacknowledged
from motor_sim.ros.executors import spinning
from motor_sim.ros.parameters import apply_event
from motor_sim.ros.rclpy_compat import queued
from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, make_report, parse_report
from motor_sim.step_collector import StepCollector

#: s a skip_stale_steps node waits after the plant's report for the steps still in flight.
STALE_GRACE = 0.5


class LockstepNode(Node):
    """Collects stamped inputs per step and calls :meth:`answer` when a step is complete."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.declare_parameter(
            "plant_node",
            nodes.PLANT,
            ParameterDescriptor(
                description="Plant node whose final report ends this node.", read_only=True
            ),
        )
        self.declare_parameter(
            "wait_for_subscribers",
            0,
            ParameterDescriptor(
                description="Hold answers until every output has this many matched subscribers "
                "(for example the plant and the recorder).",
                read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=1000, step=1)],
            ),
        )
        self.declare_parameter(
            "wait_for_observers",
            0,
            ParameterDescriptor(
                description="Subscribers besides the recorder that every output also waits for "
                "(a live view or a Foxglove bridge), so an observer matched early cannot stand "
                "in for the recorder.",
                read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=1000, step=1)],
            ),
        )
        self.declare_parameter(
            "skip_stale_steps",
            False,
            ParameterDescriptor(
                description="Answer only the newest complete step and drop older ones "
                "(realtime runs, where the plant applies the latest command it received).",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "events",
            "",
            ParameterDescriptor(
                description="Scheduled changes of this node (YAML list, see motor_sim.events), "
                "applied at the first step at or after their time.",
                read_only=True,
            ),
        )
        self._schedule = Schedule(from_parameter(self.get_parameter("events").value))
        self._plant_node = self.get_parameter("plant_node").value
        self._wanted = self.get_parameter("wait_for_subscribers").value
        self._observers = self.get_parameter("wait_for_observers").value
        self._skip_stale = self.get_parameter("skip_stale_steps").value
        #: s to sleep after taking every queued input (0: answer each input as it arrives). A
        #: node off the critical path (the reference generator, answering ahead) sets it, so a
        #: burst of inputs costs one wake-up instead of one each.
        self.batch_pause = 0.0
        self.steps = StepCollector(self._skip_stale)
        self._stop_at: float | None = None
        self.counts: dict[str, int] = {}
        self._gated: list[tuple[Any, int]] = []
        self._publishers_by_topic: dict[str, Any] = {}
        self._input_topics: list[str] = []
        self._inputs: list[tuple[Any, Callable[[Any], None]]] = []
        self._pub_report = self.create_publisher(
            messages.DiagnosticStatus, REPORT_TOPIC, REPORT_QOS
        )
        self.create_subscription(
            messages.DiagnosticStatus, REPORT_TOPIC, self._on_report, REPORT_QOS
        )
        self.finished = False
        self.stop_requested = False
        self._plant_seen = False
        self._plant_gone_since: float | None = None
        if len(self._schedule):
            self.add_output(messages.DiagnosticArray, topics.EVENTS)

    # -- wiring -----------------------------------------------------------------------------------
    def add_raw_input(
        self, key: str, msg_type: type, topic: str, decode: Callable[[bytes], tuple[int, Any]]
    ) -> None:
        """Require a value from ``topic`` for every step, taken as CDR bytes: ``decode(data)``
        gives ``(stamp_ns, value)`` (:mod:`motor_sim.ros.wire`; no rclpy message is built)."""
        self.steps.require(key)
        self._input_topics.append(topic)
        offer = self.steps.offer

        def on_data(data: bytes) -> None:
            if offer(key, *decode(data)) and not self._skip_stale and self.ready():
                self.flush()

        sub = self.create_subscription(msg_type, topic, on_data, qos.LOCKSTEP, raw=True)
        self._inputs.append((sub, on_data))

    def add_output(
        self,
        msg_type: type,
        topic: str,
        primary: bool = False,
        recorder: bool = True,
        observed: bool = True,
    ) -> Any:
        """A reliable publisher on ``topic``, counted for the report.

        Answers wait until the ``primary`` output has ``wait_for_subscribers`` matched
        subscribers and every other output the recorder (unless ``recorder`` is false: the
        recorder takes it from a batch) and, if ``observed``, ``wait_for_observers`` more.
        """
        pub = self.create_publisher(msg_type, topic, qos.LOCKSTEP)
        self.counts[topic] = 0
        self._publishers_by_topic[topic] = pub
        wanted = int(recorder) + (self._observers if observed else 0)
        if self._wanted and (primary or wanted):
            self._gated.append((pub, self._wanted if primary else wanted))
        return pub

    def publish(self, topic: str, msg: Any) -> None:
        """Publish ``msg`` on one of this node's outputs and count it."""
        backpressure.publish(self._publishers_by_topic[topic], msg)
        self.counts[topic] += 1

    # -- answering --------------------------------------------------------------------------------
    def ready(self) -> bool:
        """Whether every gated output has had the expected number of matched subscribers (once
        it had, a subscriber leaving later does not hold the answers)."""
        if self._gated and all(p.get_subscription_count() >= n for p, n in self._gated):
            self._gated = []
        return not self._gated

    @property
    def has_pending(self) -> bool:
        """Whether complete steps wait for an answer."""
        return self.steps.has_pending

    def flush(self) -> None:
        """Answer every complete step, in stamp order (with skip_stale_steps: the newest)."""
        for ns, inputs in self.steps.take():
            self._apply_events(ns)
            self.answer(ns, inputs)
        if self.steps.done:
            self.finish()

    def _apply_events(self, stamp_ns: int) -> None:
        """Apply this node's events due at this step as parameter changes, and record them."""
        for event in self._schedule.due(stamp_ns):
            result = apply_event(self, event)
            self.publish(
                topics.EVENTS, messages.event_record(stamp_ns, self.get_name(), event, result)
            )

    def answer(self, stamp_ns: int, inputs: dict[str, Any]) -> None:
        """Answer the step stamped ``stamp_ns`` given its ``inputs`` (override)."""
        raise NotImplementedError

    # -- ending -----------------------------------------------------------------------------------
    def end_outputs(self) -> None:
        """Publish what is held back (a partly filled batch) before the report (override)."""

    def _on_report(self, msg: Any) -> None:
        """The plant finished: answer up to its last step (also the final state), then stop."""
        name, counts = parse_report(msg)
        if name != self._plant_node or self.finished:
            return
        self.steps.plant_finished([counts[t] for t in self._input_topics if t in counts])
        if self._skip_stale:
            self._stop_at = time.monotonic() + STALE_GRACE
        if self.steps.has_pending and self.ready():
            self.flush()
        if self.steps.done:
            self.finish()

    def finish(self) -> None:
        """Publish this node's publication report and wait for it to be acknowledged."""
        if self.finished:
            return
        self.finished = True
        self.end_outputs()
        self._pub_report.publish(make_report(self.get_name(), self.counts))
        late = wait_for_acks([*self._publishers_by_topic.values(), self._pub_report], ACK_TIMEOUT)
        warn_unacknowledged(self.get_logger(), late, ACK_TIMEOUT)

    def spin_until_finished(self) -> None:
        """Spin until the plant's final report arrived."""
        # Draining the inputs by hand is safe only with the wait-set executor: the EventsExecutor
        # keeps an event per message it was told about, and with thousands queued (a realtime
        # backlog) it stops delivering.
        draining = self._skip_stale or self.batch_pause > 0.0
        with spinning(self, "single" if draining else None) as executor:
            next_check = time.monotonic()
            while rclpy.ok(context=self.context) and not self.finished:
                executor.spin_once(timeout_sec=0.01)
                if draining:  # everything queued first (skip_stale: only the newest answered)
                    for sub, on_msg in self._inputs:
                        for msg in queued(sub):
                            on_msg(msg)
                if self.has_pending and self.ready():
                    self.flush()
                if self.stop_requested or (
                    self._stop_at is not None and time.monotonic() > self._stop_at
                ):
                    self.finish()
                elif time.monotonic() >= next_check:
                    next_check = time.monotonic() + 0.5
                    self._check_plant()
                if self.batch_pause > 0.0 and not self.finished:
                    time.sleep(self.batch_pause)

    def _check_plant(self) -> None:
        """Stop when the plant disappeared (killed): its final report will never come."""
        present = self._plant_node in self.get_node_names()
        self._plant_seen |= present
        if present or not self._plant_seen:
            self._plant_gone_since = None
            return
        if self._plant_gone_since is None:
            self._plant_gone_since = time.monotonic()
        elif time.monotonic() - self._plant_gone_since > 1.0:
            self.get_logger().error(f"plant node '{self._plant_node}' is gone: stopping")
            self.finish()
