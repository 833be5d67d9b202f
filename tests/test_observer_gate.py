"""An observer (the Foxglove bridge, the lab's monitor) subscribed before the recorder must not
open a node's start-up gate: every output waits for the recorder *and* the observers, so no
sample goes out while the recorder is unmatched (the bridge test's recorder once missed the
first ``/motor/current`` sample, another time the first ``/pid_controller/signals`` one).

Real nodes and subscriptions in one private rclpy context; the gates are read, never stepped.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from motor_sim import topics
from motor_sim.ros.batches import batch_topic
from motor_sim.ros.qos import LOCKSTEP
from servo_sim.paths import config_dir
from servo_sim.tools.replay import message_class

DC_MOTOR = str(config_dir() / "models" / "dc_motor.yaml")
ROS_OWN = ("/rosout", "/parameter_events")


def _subscribe(node: Node, of: Node, only: tuple[str, ...] = ()) -> None:
    """Subscribe ``node`` to the topics ``of`` publishes (``only`` those, if given)."""
    for pub in of.publishers:
        if pub.topic_name in ROS_OWN or (only and pub.topic_name not in only):
            continue
        node.create_subscription(pub.msg_type, pub.topic_name, lambda _: None, LOCKSTEP, raw=True)


def _spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + 30.0
    while not done():
        assert time.monotonic() < deadline, f"not within 30 s: {what}"
        executor.spin_once(timeout_sec=0.01)


def _outputs(node: Node) -> list[str]:
    return [p.topic_name for p in node.publishers if p.topic_name not in ROS_OWN]


def _all_matched(node: Node, but: str) -> Callable[[], bool]:
    """Whether every output of ``node`` (rclpy's own and ``but`` aside) has a subscriber."""
    outputs = [p for p in node.publishers if p.topic_name not in (*ROS_OWN, but)]
    return lambda: all(p.get_subscription_count() >= 1 for p in outputs)


@contextmanager
def _spinning(context: Any, *nodes: Node) -> Iterator[SingleThreadedExecutor]:
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        yield executor
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


def test_the_plant_waits_for_the_recorder_beside_an_observer(rclpy_context) -> None:
    """Observer and controller matched: the gate still names the recorder's /motor/state/batch
    (it writes the contract topics from it) and /diagnostics as missing, and not the contract
    topics, which wait for the observer alone; once a recorder subscribes it opens."""
    from motor_sim.ros.plant_node import MotorSimNode

    plant = MotorSimNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("model_file", value=DC_MOTOR),
            Parameter("wait_for_state_subscribers", value=1),  # the controller
            Parameter("wait_for_observers", value=1),
        ],
    )
    watcher, controller, recorder = (
        Node(name, context=rclpy_context) for name in ("observer", "controller", "recorder")
    )
    outputs = [p.topic_name for p in plant.publishers if p.topic_name not in ROS_OWN]
    with _spinning(rclpy_context, plant, watcher, controller, recorder) as executor:
        contract = tuple(t for t in outputs if not t.startswith(topics.STATE))
        _subscribe(watcher, plant, only=contract)
        _subscribe(controller, plant, only=(topics.STATE,))
        controller.create_publisher(
            message_class(topics.MESSAGE_TYPES[topics.VOLTAGE_COMMAND]),
            topics.VOLTAGE_COMMAND,
            LOCKSTEP,
        )
        by_topic = {p.topic_name: p for p in plant.publishers}
        for topic in (*contract, topics.STATE):
            _spin_until(executor, lambda t=topic: by_topic[t].get_subscription_count() >= 1, topic)
        _spin_until(executor, lambda: plant._sub_command.get_publisher_count() >= 1, "command")
        missing = plant.peers.missing()
        assert missing == [
            f"{batch_topic(topics.STATE)} subscribers (1)",
            f"{topics.DIAGNOSTICS} subscribers (2)",
        ], missing
        _subscribe(recorder, plant, only=(batch_topic(topics.STATE), topics.DIAGNOSTICS))
        _spin_until(executor, lambda: not plant.peers.missing(), "the gate opened")


def test_a_controller_waits_for_the_recorder_of_its_signals_beside_an_observer(
    rclpy_context,
) -> None:
    """The command has its plant and observer, the signals only the observer: no answer may go
    out until a recorder subscribes to the signals' batches too."""
    from controllers.ros.controller_node import ControllerNode

    pid = ControllerNode(
        "pid",
        context=rclpy_context,
        parameter_overrides=[
            Parameter("wait_for_subscribers", value=2),  # plant and observer (no recorder here)
            Parameter("wait_for_observers", value=1),
        ],
    )
    signals = batch_topic(topics.controller_signals(pid.get_name()))
    watcher, plant, recorder = (
        Node(name, context=rclpy_context) for name in ("observer", "plant", "recorder")
    )
    with _spinning(rclpy_context, pid, watcher, plant, recorder) as executor:
        _subscribe(watcher, pid, only=tuple(o for o in _outputs(pid) if o != signals))
        _subscribe(plant, pid, only=(topics.VOLTAGE_COMMAND,))
        command = next(p for p in pid.publishers if p.topic_name == topics.VOLTAGE_COMMAND)
        _spin_until(executor, _all_matched(pid, signals), "the observer matched every output")
        _spin_until(executor, lambda: command.get_subscription_count() >= 2, "the plant")
        assert not pid.ready(), f"ready with only the observer on {signals}"
        _subscribe(recorder, pid, only=(signals,))
        _spin_until(executor, pid.ready, "the controller became ready")
