"""The plant node ``motor_sim``: integrates the motor and publishes its state at simulation time.

Lockstep (default): publish the state of step k, wait for the voltage command stamped with step
k, advance. Deterministic, and as fast as the loop allows. Realtime: one step per period of
wall-clock time (absolute deadlines) with the latest command held (zero-order hold).
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from motor_sim import nodes, realtime_loop, run_events, topics, torque_rating
from motor_sim.drive import CommandMailbox, Deadlines, PeerGate, Watchdog, wait_for
from motor_sim.drive_status import DriveStatus
from motor_sim.events import Schedule, from_parameter
from motor_sim.plant import PlantSample
from motor_sim.plant_changes import PlantChanges, owns_plant_parameter
from motor_sim.plant_settings import (
    MODEL_PREFIX,
    SETTINGS,
    SETTINGS_BY_NAME,
    build_plant,
    resolve_settings,
)
from motor_sim.profiles import parse_profile_text
from motor_sim.ros import backpressure, messages, qos, wire
from motor_sim.ros.backpressure import ACK_TIMEOUT, wait_for_acks, warn_unacknowledged
from motor_sim.ros.batches import RowBatch, batch_topic
from motor_sim.ros.contract_wire import ContractBytes
from motor_sim.ros.executors import spinning
from motor_sim.ros.node_main import run_node
from motor_sim.ros.parameters import (
    apply_event,
    declare_model_parameters,
    declare_settings,
    parameter_values,
)
from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, make_report


class MotorSimNode(Node):
    """Adapts :class:`motor_sim.plant.Plant` to topics and parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__(nodes.PLANT, **kwargs)
        self._accepting_runtime_changes = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        declare_settings(self, SETTINGS)
        model_file = self.get_parameter("model_file").value
        self.settings = resolve_settings({"model_file": model_file, **self._setting_values()})
        declare_model_parameters(self, self.settings.model_file, MODEL_PREFIX)
        self.settings = resolve_settings(self._all_values())
        self.plant = build_plant(self.settings)
        self.changes = PlantChanges(self._all_values(), self.settings, self._command_publishers)
        self._accepting_runtime_changes = True

        self._counts: dict[str, int] = {}
        self._pub_state = self._publisher(messages.JointState, topics.STATE)
        self._pub_state_batch = self._publisher(messages.JointState, batch_topic(topics.STATE))
        self._pub_clock = self._publisher(messages.Clock, topics.CLOCK)
        self._pub_joint = self._publisher(messages.JointState, topics.JOINT_STATES)
        self._pub_tach = self._pub_current = None
        if self.plant.has_output("tach_voltage"):
            self._pub_tach = self._publisher(messages.Vector3Stamped, topics.TACH_VOLTAGE)
        if self.plant.has_current:
            self._pub_current = self._publisher(messages.Vector3Stamped, topics.CURRENT)
        self._pub_voltage = self._publisher(messages.Vector3Stamped, topics.VOLTAGE)
        absent = {"tach_voltage": self._pub_tach is None, "current": self._pub_current is None}
        self._state_fields = tuple(f for f in topics.STATE_FIELDS if not absent.get(f, False))
        self._state_rows = RowBatch(self._state_fields)
        #: The contract topics this model publishes (also written to the bag from /motor/state).
        self._derived = [
            (topic, pub)
            for topic, pub in (
                (topics.JOINT_STATES, self._pub_joint),
                (topics.TACH_VOLTAGE, self._pub_tach),
                (topics.CLOCK, self._pub_clock),
                (topics.VOLTAGE, self._pub_voltage),
                (topics.CURRENT, self._pub_current),
            )
            if pub is not None
        ]
        self._pub_diag = self._publisher(messages.DiagnosticArray, topics.DIAGNOSTICS)
        self.status = DriveStatus(safe_state=self.settings.safe_state)
        self.rating = torque_rating.rating_for(
            self.settings.output_torque_rating, self.plant.period, self.plant.has_output("torque")
        )
        self.stop_requested = False
        self._pub_report = self.create_publisher(
            messages.DiagnosticStatus, REPORT_TOPIC, REPORT_QOS
        )
        self.mailbox = CommandMailbox(self.settings.command_source)
        self.watchdog = Watchdog(self.status)
        self._external_load = 0.0
        self._load_profile = parse_profile_text(
            "load_torque_profile", self.settings.load_torque_profile
        )
        self._pub_load = None
        if self._load_profile is not None:
            self._pub_load = self._publisher(messages.WrenchStamped, topics.APPLIED_LOAD_TORQUE)
        self._sub_command = self.create_subscription(
            messages.Vector3Stamped,
            topics.VOLTAGE_COMMAND,
            self._on_command,
            qos.LOCKSTEP,
            raw=True,
        )
        self._sub_load = self.create_subscription(
            messages.WrenchStamped, topics.LOAD_TORQUE, self._on_load_torque, qos.LOCKSTEP
        )
        self._load_msg = messages.WrenchStamped()
        # The step's messages as CDR bytes (motor_sim.ros.wire): no rclpy message per step.
        self._wire_state: dict[str, wire.Packer] = {}
        self._contract = ContractBytes()
        self._voltage_source = ""
        self._schedule = Schedule(from_parameter(self.settings.events))
        self._pub_events = None
        if len(self._schedule):
            self._pub_events = self._publisher(messages.DiagnosticArray, topics.EVENTS)
        self.finished = False
        self.late_steps = 0
        # realtime: when each of the last steps started (monotonic s), for the jitter report
        self._wake_times: deque[float] = deque(maxlen=1_000_000)
        self.realtime_priority_applied = 0
        steps = round(self.settings.duration / self.plant.period)
        self._last_step = steps if self.settings.duration > 0.0 else None
        self._progress_every = max(1, steps // 100) if self._last_step else 1000
        self.get_logger().info(
            f"model {self.settings.model_file} ({self.settings.plant_equations}), "
            f"period {self.plant.period} s, {self.settings.timing_mode}, "
            f"{'until stopped' if self._last_step is None else f'{self._last_step} steps'}"
        )
        self.peers = self._peer_gate()

    # -- parameters -------------------------------------------------------------------------------
    def _setting_values(self) -> dict:
        return {s.name: self.get_parameter(s.name).value for s in SETTINGS}

    def _all_values(self) -> dict:
        """Settings and model parameters (not rclpy's own, such as use_sim_time)."""
        return {
            name: value
            for name, value in parameter_values(self).items()
            if owns_plant_parameter(name)
        }

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a change as a whole (:mod:`motor_sim.plant_changes`); it applies at the next
        step boundary. Names the plant does not own (use_sim_time) are left to rclpy."""
        if not self._accepting_runtime_changes:
            return self._validate_declaration(params)
        reason = self.changes.set({p.name: p.value for p in params})
        return SetParametersResult(successful=not reason, reason=reason)

    def _command_publishers(self) -> list[str]:
        """The nodes publishing on /motor/voltage_command now: the command sources a plant
        started without ``command_sources`` accepts (a servo-sim run always gives them)."""
        return [i.node_name for i in self.get_publishers_info_by_topic(topics.VOLTAGE_COMMAND)]

    def _validate_declaration(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            setting = SETTINGS_BY_NAME.get(p.name)
            reason = setting.check(p.value) if setting is not None else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_pending_changes(self) -> None:
        """Rebuild the plant with the accepted changes at a step boundary (state kept)."""
        plant = self.changes.rebuild(self.plant)
        self.settings = self.changes.settings
        self.mailbox.command_source = self.settings.command_source
        if plant is not self.plant:
            self.plant = plant
            self.get_logger().info(f"parameters applied at step {plant.step_index}")

    # -- topics -----------------------------------------------------------------------------------
    def _publisher(self, msg_type, topic: str):
        self._counts[topic] = 0
        return self.create_publisher(msg_type, topic, qos.LOCKSTEP)

    def _on_command(self, data: bytes) -> None:
        """Keep every source's commands by stamp; ``command_source`` picks one at each step."""
        source, stamp_ns, value = wire.vector3_frame_x(data)
        self.mailbox.put(source, stamp_ns, value, self.plant.stamp_ns)

    def _on_load_torque(self, msg) -> None:
        """An external load torque, held until the next one arrives (added to the profile)."""
        self._external_load = msg.wrench.torque.z

    def _load_torque(self) -> float:
        """Load torque over the coming step: the profile at t_k plus the external input."""
        if self._load_profile is None:
            return self._external_load
        load = self._load_profile(self.plant.stamp_ns * 1e-9).value + self._external_load
        msg = self._load_msg
        messages.set_stamp(msg.header.stamp, self.plant.stamp_ns)
        msg.wrench.torque.z = load
        backpressure.publish(self._pub_load, msg)
        self._counts[topics.APPLIED_LOAD_TORQUE] += 1
        return load

    def publish_sample(self, sample: PlantSample) -> None:
        """Publish /motor/state, then the contract topics that have subscribers, all stamped
        with the step's sim time.

        /motor/state carries the whole step in one message, the only one on the loop's critical
        path. The recorder takes its rows from /motor/state/batch (motor_sim.ros.batches) and
        writes the contract topics from them. A contract topic goes on the wire too while it
        has a subscriber (a live view, a bridge, a user's node); it is counted in the report
        either way, since the bag holds it.
        """
        if sample.step % self._progress_every == 0:
            run_events.emit(run_events.PROGRESS, t=sample.t, step=sample.step)
        ns = sample.stamp_ns
        state = self._wire_state.get(self._voltage_source)
        if state is None:
            state = self._wire_state[self._voltage_source] = wire.named_values(
                self._state_fields, self._voltage_source
            )
        values = sample._asdict()
        if self.rating is not None:  # the gear's rating: reported at once when crossed
            self.rating.add(sample.torque)
            if self.rating.changed():
                self.publish_diagnostics()
        row = [values[f] for f in self._state_fields]
        backpressure.publish(self._pub_state, state.pack(ns, *row))
        counts = self._counts
        counts[topics.STATE] += 1
        for batch in self._state_rows.add(ns, row, self._voltage_source):
            self._publish_state_batch(batch)
        for topic, pub in self._derived:
            counts[topic] += 1
            if pub.get_subscription_count():
                data = self._contract.pack(topic, self._voltage_source, ns, values)
                backpressure.publish(pub, data)

    def _publish_state_batch(self, batch: bytes | None) -> None:
        """The recorder's feed: /motor/state's rows, BATCH_STEPS steps per message."""
        if batch is not None:
            backpressure.publish(self._pub_state_batch, batch)
            self._counts[batch_topic(topics.STATE)] += 1

    # -- loops ------------------------------------------------------------------------------------
    def _peer_gate(self) -> PeerGate:
        """What must be matched before step 0: with ``wait_for_state_subscribers`` set, that
        many /motor/state subscribers (the drivers), the recorder on /motor/state/batch (it
        writes the contract topics from it), ``wait_for_observers`` on every contract topic
        and the recorder plus the observers on every other output; else, with
        ``wait_for_subscribers`` set, the wanted /joint_states, /clock and tach subscribers and
        the recorder on every other output. In lockstep also the command publisher."""
        gate = PeerGate()
        settings = self.settings
        wanted = settings.wait_for_subscribers
        state_wanted = settings.wait_for_state_subscribers
        if wanted == 0 and state_wanted == 0:
            return gate
        observers = settings.wait_for_observers
        # The recorder and every observer: an observer subscribed before the recorder (a
        # bridge made ahead of the nodes) must not open the gate while the recorder is unmatched.
        recorded = 1 + observers

        def subscribers(topic: str, pub: Any, count: int) -> None:
            if pub is not None and count > 0:  # an output this model has
                gate.need(f"{topic} subscribers ({count})", pub.get_subscription_count, count)

        if state_wanted:
            subscribers(topics.STATE, self._pub_state, state_wanted)
            subscribers(batch_topic(topics.STATE), self._pub_state_batch, 1)  # the recorder
            for topic, pub in self._derived:
                subscribers(topic, pub, observers)
        else:
            subscribers(topics.JOINT_STATES, self._pub_joint, wanted)
            clock, tach = settings.wait_for_clock_subscribers, settings.wait_for_tach_subscribers
            subscribers(topics.CLOCK, self._pub_clock, clock or 1)
            subscribers(topics.TACH_VOLTAGE, self._pub_tach, tach or 1)
            subscribers(topics.VOLTAGE, self._pub_voltage, recorded)
            subscribers(topics.CURRENT, self._pub_current, recorded)
        if settings.timing_mode == "lockstep":
            gate.need(
                f"{topics.VOLTAGE_COMMAND} publisher", self._sub_command.get_publisher_count, 1
            )
        subscribers(topics.DIAGNOSTICS, self._pub_diag, recorded)
        subscribers(topics.EVENTS, self._pub_events, recorded)
        subscribers(topics.APPLIED_LOAD_TORQUE, self._pub_load, recorded)
        return gate

    def wait_for_peers(self, executor) -> None:
        """Block until every expected peer is matched, so no step is published to nobody."""
        self.peers.wait(lambda s: executor.spin_once(timeout_sec=s), self.settings.startup_timeout)

    def _done(self) -> bool:
        return self._last_step is not None and self.plant.step_index >= self._last_step

    def _stopping(self) -> bool:
        return self.stop_requested or not rclpy.ok(context=self.context)

    def _wait_for_command(self, executor, stamp: int) -> tuple[str, float] | None:
        """Spin until the command of ``stamp`` from the active source arrived.

        The first command may wait up to ``startup_timeout``: the driving nodes hold their
        answers until all their outputs (the recorder's subscriptions too) are matched.
        """
        timeout = self.settings.startup_timeout if stamp == 0 else self.settings.command_timeout
        return wait_for(
            lambda: self.mailbox.command_for(stamp),
            lambda s: executor.spin_once(timeout_sec=s),
            timeout,
            self._stopping,
        )

    def run_lockstep(self, executor) -> None:
        """Publish step k, wait for its command, advance; until the duration is reached.

        Every state the plant steps into is published, also when a stop arrives during the
        step that timed out (so /joint_states always counts steps + 1).
        """
        self.publish_sample(self.plant.sample())
        while rclpy.ok(context=self.context) and not self.stop_requested and not self._done():
            stamp = self.plant.stamp_ns
            self._apply_events(stamp)
            self._apply_pending_changes()
            answer = self._wait_for_command(executor, stamp)
            if answer is None and self._stopping():
                break
            if answer is None:
                answer = ("", self._enter_safe_state())
            elif self.watchdog.command_arrived():
                self._report_resumed()
            self.mailbox.drop_through(stamp)
            self._voltage_source = answer[0]
            self._step(answer[1])
            self.publish_sample(self.plant.sample())
        self.finish()

    def _step(self, command: float) -> None:
        """Advance the plant, then report altered commands and the drive status."""
        rejected = self.plant.rejected_commands
        self.plant.step(command, self._load_torque())
        if self.plant.rejected_commands > rejected:
            self.get_logger().warn(
                f"non-finite command {command!r} rejected at step {self.plant.step_index - 1}; "
                f"holding {self.plant.sample().voltage} V "
                f"({self.plant.rejected_commands} so far)",
                throttle_duration_sec=1.0,
            )
        rejected, clamped = self.plant.rejected_commands, self.plant.clamped_commands
        if self.plant.step_index % self.settings.diagnostics_every == 0 or self.status.changed(
            rejected, clamped
        ):
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """The drive status on /diagnostics, stamped with the current step."""
        level, message, values = self.status.report(
            self.plant.rejected_commands, self.plant.clamped_commands, self.plant.voltage_max
        )
        rating = self.rating
        more = () if rating is None else ((torque_rating.STATUS_LABEL, *rating.report()),)
        msg = messages.diagnostics(
            self.plant.stamp_ns, self.get_name(), level, message, values, more
        )
        backpressure.publish(self._pub_diag, msg)
        self._counts[topics.DIAGNOSTICS] += 1

    def _enter_safe_state(self) -> float:
        """No valid command in time: count it, log it once per streak, return the safe voltage."""
        if self.watchdog.timed_out():
            self.get_logger().error(
                f"no valid command for {self.settings.command_timeout} s at step "
                f"{self.plant.step_index}: safe state ({self.settings.safe_state})"
            )
            run_events.emit(
                run_events.SAFE_STATE, t=self.plant.stamp_ns * 1e-9, step=self.plant.step_index
            )
        return self.plant.safe_voltage(self.settings.safe_state)

    def _report_resumed(self) -> None:
        self.get_logger().info(f"commands resumed at step {self.plant.step_index}")
        run_events.emit(
            run_events.COMMANDS_RESUMED, t=self.plant.stamp_ns * 1e-9, step=self.plant.step_index
        )

    def _apply_events(self, stamp: int) -> None:
        """Apply the plant's events due at this step (swaps, parameters) and record them."""
        for event in self._schedule.due(stamp):
            result = apply_event(self, event)
            backpressure.publish(
                self._pub_events, messages.event_record(stamp, self.get_name(), event, result)
            )
            self._counts[topics.EVENTS] += 1

    def run_realtime(self, executor) -> None:
        """Advance one step per wall-clock period with the latest command held.

        Steps are due at absolute deadlines (:class:`motor_sim.drive.Deadlines`): between them
        the executor takes commands; a late step runs at once and is counted in ``late_steps``.
        """
        prepared = self._raise_priority()
        self.publish_sample(self.plant.sample())
        self.mailbox.restart_watch()  # the watchdog starts with the steps
        deadlines = Deadlines(self.plant.period)
        while not self._stopping() and not self._done():
            remaining = deadlines.remaining()
            if remaining > realtime_loop.SPIN_S:
                # Take commands until shortly before the deadline, then spin on the clock:
                # a sleep wakes up late by the scheduler's latency, a spin does not.
                executor.spin_once(timeout_sec=min(remaining - realtime_loop.SPIN_S, 0.1))
                continue
            if remaining > 0.0:
                realtime_loop.wait_until(deadlines.due, spin_s=0.0)
            elif remaining < -deadlines.period:
                # Late: take what already arrived (commands, parameter requests) without
                # waiting, so a loop that cannot keep up does not starve its executor.
                executor.spin_once(timeout_sec=0.0)
            self._wake_times.append(time.monotonic())
            deadlines.take()
            self.late_steps = deadlines.late_steps
            self._apply_events(self.plant.stamp_ns)
            self._apply_pending_changes()
            if self.mailbox.silent_for() > self.settings.command_timeout:
                command = self._enter_safe_state()
            else:
                if self.watchdog.command_arrived():
                    self._report_resumed()
                command = self.mailbox.latest
            self._step(command)
            self.publish_sample(self.plant.sample())
        realtime_loop.release(prepared)
        self.finish()

    def _raise_priority(self) -> realtime_loop.Prepared:
        """SCHED_FIFO (the stepping thread at ``realtime_priority``, the process's DDS threads
        one below), locked memory and no garbage collection in the loop when
        ``realtime_priority`` asks for it (each where permitted)."""
        priority = self.settings.realtime_priority
        if priority <= 0:
            return realtime_loop.Prepared()
        # The DDS threads too (one below): the stepping thread waits on their locks.
        prepared = realtime_loop.prepare(priority, process_threads=True)
        for refusal in prepared.refused:
            self.get_logger().warn(f"realtime_priority {priority}: {refusal}")
        self.realtime_priority_applied = prepared.fifo_priority
        self.get_logger().info(
            f"realtime_priority {priority}: SCHED_FIFO {prepared.fifo_priority}, memory locked "
            f"{prepared.memory_locked}, garbage collector off in the loop"
        )
        return prepared

    def finish(self) -> None:
        """Report what was published, then give reliable subscribers up to 5 s to acknowledge
        it (a dead subscriber never does; it must not hold the plant)."""
        self.finished = True
        self._publish_state_batch(self._state_rows.flush())
        self.publish_diagnostics()
        backpressure.publish(self._pub_report, make_report(self.get_name(), self._counts))
        run_events.emit(
            run_events.PLANT_FINISHED,
            t=self.plant.stamp_ns * 1e-9,
            steps=self.plant.step_index,
            command_timeouts=self.status.command_timeouts,
            stopped=self.stop_requested,
            rejected_commands=self.plant.rejected_commands,
            clamped_commands=self.plant.clamped_commands,
            torque_rating=None if self.rating is None else self.rating.summary(),
            late_steps=self.late_steps,
            wake_jitter_us=realtime_loop.jitter_us(self._wake_times, self.plant.period),
            realtime_priority=self.realtime_priority_applied,
            cpus=sorted(os.sched_getaffinity(0)),
            counts=self._counts,
        )
        publishers = [
            p
            for p in (
                self._pub_state,
                self._pub_state_batch,
                self._pub_clock,
                self._pub_joint,
                self._pub_tach,
                self._pub_voltage,
                self._pub_current,
                self._pub_load,
                self._pub_events,
                self._pub_diag,
                self._pub_report,
            )
            if p is not None
        ]
        warn_unacknowledged(self.get_logger(), wait_for_acks(publishers, ACK_TIMEOUT), ACK_TIMEOUT)


def _spin(node: MotorSimNode) -> None:
    with spinning(node) as executor:
        node.wait_for_peers(executor)
        if node.settings.timing_mode == "lockstep":
            node.run_lockstep(executor)
        else:
            node.run_realtime(executor)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``motor_sim_node``."""
    return run_node(nodes.PLANT, MotorSimNode, _spin, args)


if __name__ == "__main__":
    sys.exit(main())
