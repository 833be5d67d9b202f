"""The controller node over real DDS: one step in, the command and the law's signals out.

A test node plays plant (``/motor/state``) and reference generator for one step; the SMC node
in a subprocess answers it. The command and ``/smc_controller/signals`` must equal the law run in
this process on the same inputs, and with ``signal_topics`` each signal also arrives on its own
topic with the same value.
"""

from __future__ import annotations

import sys

import pytest
import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from controllers.base import Measurement, Reference
from controllers.registry import (
    DEFAULT_SIGNALS,
    SIGNAL_NAMES,
    default_gains,
    gains_from_parameters,
    law_kind,
)
from motor_sim.ros import qos
from motor_sim.ros.executors import release

GAINS = {"c": 2.0, "k": 3.0, "inertia": 0.5, "u_min": -4.0, "u_max": 4.0}
STAMP_NS = 7_000_000  # step 7 of a 1 ms run
THETA, OMEGA = 0.3, -0.2
REF = Reference(theta=1.0, omega=0.5, accel=-0.1)


def _expected() -> tuple[float, dict[str, float]]:
    law_cls, _ = law_kind("smc")
    law = law_cls(gains_from_parameters("smc", {**default_gains("smc"), **GAINS}))
    u = law.update(STAMP_NS * 1e-9, Measurement(theta=THETA, omega=OMEGA), REF)
    return u, {SIGNAL_NAMES[s]: law.signals[s] for s in law.SIGNALS if s in DEFAULT_SIGNALS}


@pytest.mark.parametrize("separate", [False, True], ids=["bundle", "bundle+topics"])
def test_one_step_command_and_signals(start_process, rclpy_context, separate, wait_until) -> None:
    args = [sys.executable, "-m", "controllers.ros.controller_node", "smc", "--ros-args"]
    for name, value in {**GAINS, "signal_topics": separate}.items():
        args += ["-p", f"{name}:={str(value).lower() if isinstance(value, bool) else value}"]
    proc = start_process(args)

    node = rclpy.create_node("fake_plant", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    got: dict[str, object] = {}
    subs = [
        node.create_subscription(
            Vector3Stamped,
            "/motor/voltage_command",
            lambda m: got.setdefault("cmd", m),
            qos.LOCKSTEP,
        ),
        node.create_subscription(
            JointState,
            "/smc_controller/signals",
            lambda m: got.setdefault("bundle", m),
            qos.LOCKSTEP,
        ),
    ]
    u, signals = _expected()
    for name in signals:
        sub = node.create_subscription(
            Vector3Stamped,
            f"/smc_controller/{name}",
            lambda m, n=name: got.setdefault(n, m),
            qos.LOCKSTEP,
        )
        if separate:
            subs.append(sub)
    pub_state = node.create_publisher(JointState, "/motor/state", qos.LOCKSTEP)
    pub_ref = node.create_publisher(JointTrajectory, "/reference", qos.LOCKSTEP)
    try:

        def matched() -> bool:
            executor.spin_once(timeout_sec=0.05)
            inputs = pub_state.get_subscription_count() > 0 and pub_ref.get_subscription_count() > 0
            return inputs and all(sub.get_publisher_count() > 0 for sub in subs)

        wait_until(matched, 30.0, "the controller's subscriptions and publishers")
        # the plant's one-message state: named values (motor_sim.topics.STATE_FIELDS)
        state = JointState(
            name=["theta", "omega", "torque", "voltage"], position=[THETA, OMEGA, 0.0, 0.0]
        )
        ref = JointTrajectory(joint_names=["output_shaft"])
        ref.points = [
            JointTrajectoryPoint(
                positions=[REF.theta], velocities=[REF.omega], accelerations=[REF.accel]
            )
        ]
        for msg in (state, ref):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(STAMP_NS, 1_000_000_000)
        pub_ref.publish(ref)
        pub_state.publish(state)

        wanted = {"cmd", "bundle", *(signals if separate else ())}

        def arrived() -> bool:
            executor.spin_once(timeout_sec=0.05)
            return wanted <= got.keys()

        # The node answers once it has matched our subscriptions from its side too: discovery
        # that this side already saw can take many seconds more there on a loaded machine.
        wait_until(arrived, 60.0, f"{sorted(wanted)}")
    finally:
        release(executor, node)
        node.destroy_node()
    assert proc.poll() is None

    cmd, bundle = got["cmd"], got["bundle"]
    assert cmd.vector.x == u and cmd.header.frame_id == "smc_controller"
    assert (bundle.header.stamp.sec, bundle.header.stamp.nanosec) == divmod(STAMP_NS, 10**9)
    assert list(bundle.name) == list(signals)  # the law's order
    assert dict(zip(bundle.name, bundle.position, strict=True)) == signals
    assert list(bundle.velocity) == [] and list(bundle.effort) == []
    separate_topics = {k for k in got if k not in ("cmd", "bundle")}
    assert separate_topics == (set(signals) if separate else set())
    for name in separate_topics:
        assert got[name].vector.x == signals[name], name
