"""Small ROS processes of the benchmarks: ``python -m bench.ros_helpers MODE [options]``.

Modes: ``ping`` / ``pong`` (bare lockstep round trips with the project's QoS and executor),
``probe`` (timestamps /motor/state and /motor/voltage_command arrivals with perf_counter) and
``publish`` (pushes N Vector3Stamped with back-pressure, then a publication report). Each prints
one JSON line on stdout when done.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from motor_sim import topics
from motor_sim.ros import backpressure, messages, qos
from motor_sim.ros.executors import executor_kind, spinning
from motor_sim.ros.rclpy_compat import queued
from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, make_report
from motor_sim.scheduling import set_fifo

PING, PONG = "/bench/ping", "/bench/pong"


def _wait(executor, condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def ping(n: int) -> dict:
    node = Node("bench_ping")
    pub = node.create_publisher(messages.Vector3Stamped, PING, qos.LOCKSTEP)
    got: list[int] = []
    node.create_subscription(
        messages.Vector3Stamped, PONG, lambda m: got.append(int(m.vector.x)), qos.LOCKSTEP
    )
    with spinning(node) as executor:
        if not _wait(executor, lambda: pub.get_subscription_count() >= 1 and
                     node.count_publishers(PONG) >= 1, 30.0):  # fmt: skip
            raise RuntimeError("pong not matched within 30 s")
        msg = messages.Vector3Stamped()
        t0 = time.perf_counter()
        for k in range(n):
            msg.vector.x = float(k)
            messages.set_stamp(msg.header.stamp, k * 1_000_000)
            backpressure.publish(pub, msg)
            deadline = time.monotonic() + 5.0
            while not got or got[-1] != k:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"round trip {k} timed out")
                executor.spin_once(timeout_sec=1.0)
        elapsed = time.perf_counter() - t0
        msg.vector.x = -1.0
        backpressure.publish(pub, msg)
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    return {"event": "pingpong", "n": n, "seconds": elapsed, "rate": n / elapsed,
            "executor": executor_kind()}  # fmt: skip


def pong() -> dict:
    node = Node("bench_pong")
    pub = node.create_publisher(messages.Vector3Stamped, PONG, qos.LOCKSTEP)
    state = {"done": False, "n": 0}

    def on_ping(msg) -> None:
        if msg.vector.x < 0.0:
            state["done"] = True
            return
        backpressure.publish(pub, msg)
        state["n"] += 1

    node.create_subscription(messages.Vector3Stamped, PING, on_ping, qos.LOCKSTEP)
    with spinning(node) as executor:
        while rclpy.ok() and not state["done"]:
            executor.spin_once(timeout_sec=0.1)
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    return {"event": "pong", "n": state["n"]}


def probe(out: str, idle: float, limit: float = 120.0, ready: str = "", priority: int = 0) -> dict:
    if priority:  # measure at the plant's priority, or the probe's own latency dominates
        set_fifo(priority)
    node = Node("bench_probe")
    states: dict[int, float] = {}
    commands: dict[int, float] = {}
    clock = time.perf_counter

    def on_state(msg) -> None:
        states.setdefault(messages.stamp_ns(msg.header.stamp), clock())

    def on_command(msg) -> None:
        commands.setdefault(messages.stamp_ns(msg.header.stamp), clock())

    subs = [
        (node.create_subscription(messages.JointState, topics.STATE, on_state,
                                  qos.LOCKSTEP), on_state),
        (node.create_subscription(messages.Vector3Stamped, topics.VOLTAGE_COMMAND, on_command,
                                  qos.LOCKSTEP), on_command),
    ]  # fmt: skip
    # The wait-set executor: the probe takes its queues dry by hand (see LockstepNode).
    with spinning(node, "single") as executor:
        if ready:
            with open(ready, "w") as f:
                f.write("ready\n")
        last_count, last_change = 0, time.monotonic()
        give_up = time.monotonic() + limit
        try:
            while rclpy.ok() and time.monotonic() < give_up:
                executor.spin_once(timeout_sec=0.05)
                for sub, callback in subs:  # whatever queued meanwhile, stamped as it is taken
                    for msg in queued(sub):
                        callback(msg)
                if len(states) != last_count:
                    last_count, last_change = len(states), time.monotonic()
                elif last_count and time.monotonic() - last_change > idle:
                    break
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        data = {"states": sorted(states.items()), "commands": sorted(commands.items())}
        with open(out, "w") as f:
            json.dump(data, f)
    return {"event": "probe", "states": len(states), "commands": len(commands)}


def publish(n: int, topic: str) -> dict:
    node = Node("bench_publisher")
    pub = node.create_publisher(messages.Vector3Stamped, topic, qos.LOCKSTEP)
    report = node.create_publisher(messages.DiagnosticStatus, REPORT_TOPIC, REPORT_QOS)
    with spinning(node) as executor:
        if not _wait(executor, lambda: pub.get_subscription_count() >= 1 and
                     report.get_subscription_count() >= 1, 30.0):  # fmt: skip
            raise RuntimeError("recorder not matched within 30 s")
        msg = messages.Vector3Stamped()
        t_first = time.monotonic()
        for k in range(n):
            messages.set_stamp(msg.header.stamp, (k + 1) * 1_000_000)
            msg.vector.x = float(k)
            backpressure.publish(pub, msg)
        t_last = time.monotonic()
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=120.0))
        t_acked = time.monotonic()
        backpressure.publish(report, make_report(node.get_name(), {topic: n}))
        report.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    return {"event": "published", "n": n, "t_first": t_first, "t_last": t_last,
            "t_acked": t_acked}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench.ros_helpers")
    parser.add_argument("mode", choices=("ping", "pong", "probe", "publish"))
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--out", default="")
    parser.add_argument("--idle", type=float, default=2.0)
    parser.add_argument("--topic", default=topics.TACH_VOLTAGE)
    parser.add_argument("--ready", default="", help="probe: file to create once subscribed")
    parser.add_argument("--limit", type=float, default=120.0, help="probe: give up after s")
    parser.add_argument("--priority", type=int, default=0, help="probe: SCHED_FIFO priority")
    args = parser.parse_args(argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.ALL)
    try:
        if args.mode == "ping":
            result = ping(args.n)
        elif args.mode == "pong":
            result = pong()
        elif args.mode == "probe":
            result = probe(args.out, args.idle, args.limit, args.ready, args.priority)
        else:
            result = publish(args.n, args.topic)
    finally:
        rclpy.try_shutdown()
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
