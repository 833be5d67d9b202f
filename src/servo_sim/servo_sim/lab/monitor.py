"""The lab's view of a ROS run: a node in the run's domain turning the plotted topics into rows.

Subscriptions are best-effort (they match the nodes' reliable publishers without ever holding
the lockstep loop back); a row is made for every plotted step once its state arrived, with the
reference, applied voltage and signals of the same stamp where they came.
"""

from __future__ import annotations

import math
import threading
from typing import Any

from motor_sim import topics
from servo_sim.lab.runner import BASE_COLUMNS, LabRun

#: Steps a row waits for the other topics of its stamp.
LAG_STEPS = 20


class Monitor:
    """Context manager: a private rclpy context and node spinning in a thread."""

    def __init__(self, run: LabRun) -> None:
        self.run = run
        self.domain_id: int | None = None
        self._values: dict[str, dict[int, Any]] = {
            "state": {},
            "reference": {},
            "voltage": {},
            "signals": {},
        }
        self._next = 0
        self._stopping = threading.Event()
        self._lock = threading.Lock()

    def for_domain(self, domain_id: int) -> Monitor:
        self.domain_id = domain_id
        return self

    def __enter__(self) -> Monitor:
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=self.domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = rclpy.create_node(
            "servo_sim_lab", context=self.context, start_parameter_services=False
        )
        qos = QoSProfile(
            reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1000
        )
        period = self.run.exp.plant_settings.period
        self._period_ns = round(period * 1e9)

        def keep(kind: str, extract):
            def on_msg(msg: Any) -> None:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                with self._lock:
                    self._values[kind][stamp] = extract(msg)

            return on_msg

        self.node.create_subscription(
            JointState,
            topics.JOINT_STATES,
            keep("state", lambda m: (m.position[0], m.velocity[0])),
            qos,
        )
        self.node.create_subscription(
            Vector3Stamped, topics.VOLTAGE, keep("voltage", lambda m: m.vector.x), qos
        )
        if self.run.node is not None:
            self.node.create_subscription(
                JointTrajectory,
                topics.REFERENCE,
                keep("reference", lambda m: (m.points[0].positions[0], m.points[0].velocities[0])),
                qos,
            )
            self.node.create_subscription(
                JointState,
                topics.controller_signals(self.run.node),
                keep("signals", lambda m: dict(zip(m.name, m.position, strict=False))),
                qos,
            )
        # The nodes wait for one more subscriber of every output (run_experiment's observer):
        # the topics not plotted are subscribed too, their messages dropped unread.
        from motor_sim.ros.reports import REPORT_TOPIC
        from servo_sim.experiment.topology import recorded_topics
        from servo_sim.results import rundir as run_files
        from servo_sim.tools.replay import message_class

        plotted = {s.topic_name for s in self.node.subscriptions}
        exp = self.run.exp
        for topic, msgtype in recorded_topics(exp, run_files.plant_outputs(exp)).items():
            if topic not in plotted and topic != REPORT_TOPIC:
                self.node.create_subscription(
                    message_class(msgtype, topic), topic, lambda _: None, qos, raw=True
                )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="lab-monitor", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy

        self._stopping.set()
        self._thread.join(timeout=5.0)
        self._rows(final=True)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def _spin(self) -> None:
        while not self._stopping.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)
            self._rows(final=False)

    def _rows(self, final: bool) -> None:
        """Rows for the plotted steps whose state arrived, up to LAG_STEPS behind the newest."""
        run = self.run
        every = run.every
        wanted = run.columns[len(BASE_COLUMNS) :]
        with self._lock:
            states = self._values["state"]
            if not states:
                return
            newest = max(states) // self._period_ns
            last = newest if final else newest - LAG_STEPS
            while self._next <= last:
                k = self._next
                self._next += every
                stamp = k * self._period_ns
                if stamp not in states:
                    continue
                theta, omega = states.pop(stamp)
                ref = self._values["reference"].pop(stamp, (math.nan, math.nan))
                voltage = self._values["voltage"].pop(stamp, math.nan)
                signals = self._values["signals"].pop(stamp, {})
                row = [stamp * 1e-9, theta, omega, ref[0], ref[1], voltage]
                row += [signals.get(name, math.nan) for name in wanted]
                run.add([float(v) if math.isfinite(v) else None for v in row])
            # Forget what no plotted row will use.
            horizon = (self._next - every) * self._period_ns
            for values in self._values.values():
                for old in [s for s in values if s < horizon]:
                    del values[old]
