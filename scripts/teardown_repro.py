"""Start and tear down small rclpy nodes many times, as the end of a run does, and time each exit.

A round starts ``--group`` node processes in one reserved domain (localhost discovery, the
project's Fast DDS profile), each with publishers, subscriptions and parameter services like a
controller; they exchange messages on shared topics, then all finish at once and tear down
through the project's ``run_node`` and ``executors.spinning``. A node that has not exited
``--deadline`` s after it said it finished is stuck: its stacks are written (py-spy, gdb, with
``SERVO_SIM_NATIVE_STACKS=1``), then it is killed. Run it beside a CPU hog (``--hog``)::

    .venv/bin/python scripts/teardown_repro.py --rounds 200 --hog
    .venv/bin/python scripts/teardown_repro.py --rounds 200 --hog --executor single
    .venv/bin/python scripts/teardown_repro.py --rounds 200 --hog --sigint-after 0.0

``--sigint-after S`` sends SIGINT S s after a node said it finished (a supervisor's signal
arriving while the node tears down).
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

FINISHED = "teardown_repro: finished"
TOPICS = ("/repro/a", "/repro/b", "/repro/c")

#: Keeps a core busy until its parent is gone (also when the parent is killed: no orphan hog).
HOG = "import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n    pass"

def child(name: str, messages: int) -> int:
    """One node: publish ``messages`` on every topic, hear the others, then tear down."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from motor_sim.ros.executors import spinning
    from motor_sim.ros.node_main import run_node

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )  # fmt: skip

    def build() -> Node:
        node = Node(name)
        node.declare_parameter("gain", 1.0)
        node.heard = 0
        node.pubs = [node.create_publisher(Float64, t, qos) for t in TOPICS]
        node.report = node.create_publisher(Float64, "/repro/report", latched)
        node.subs = [
            node.create_subscription(Float64, t, lambda m: setattr(node, "heard", node.heard + 1),
                                     qos)
            for t in TOPICS
        ]  # fmt: skip
        return node

    def spin(node: Node) -> None:
        with spinning(node) as executor:
            sent = 0
            next_graph_check = 0.0
            deadline = time.monotonic() + 20.0
            while rclpy.ok(context=node.context) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                if sent < messages and all(p.get_subscription_count() > 0 for p in node.pubs):
                    for p in node.pubs:
                        p.publish(Float64(data=float(sent)))
                    sent += 1
                if time.monotonic() >= next_graph_check:  # as a controller looks for the plant
                    next_graph_check = time.monotonic() + 0.5
                    node.get_node_names()
                if sent >= messages and node.heard >= messages:
                    break
            # As a node's finish(): a transient-local report, then wait for the acknowledgements
            # of every publisher while the peers are leaving one by one.
            time.sleep(random.uniform(0.0, 0.5))
            node.report.publish(Float64(data=float(sent)))
            for pub in (*node.pubs, node.report):
                pub.wait_for_all_acked(Duration(seconds=5.0))
        print(FINISHED, flush=True)

    return run_node(name, build, spin, [name])


def _start(name: str, env: dict[str, str], messages: int, log: Path) -> subprocess.Popen:
    argv = [sys.executable, __file__, "--child", name, "--messages", str(messages)]
    with open(log, "w") as err:
        return subprocess.Popen(
            argv, env=env, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL,
            text=True, start_new_session=True,
        )  # fmt: skip


def _round(i: int, args, out: Path) -> list[tuple[str, float | None, Path]]:
    """One group of nodes; each node's exit time after it finished (None: stuck, killed)."""
    from servo_sim.orchestration import stacks
    from servo_sim.orchestration.domains import reserve_domain

    results = []
    with reserve_domain() as domain:
        env = domain.environment()
        env["SERVO_SIM_EXECUTOR"] = args.executor
        names = [f"node{k}" for k in range(args.group)]
        logs = {n: out / f"round{i}_{n}.log" for n in names}
        procs = {n: _start(n, env, args.messages, logs[n]) for n in names}
        finished: dict[str, float] = {}
        closed: dict[str, float] = {}  # stdout closed: the process exited

        def watch(n: str, p: subprocess.Popen) -> None:
            for line in p.stdout:
                if FINISHED in line:
                    finished[n] = time.monotonic()
                    if args.sigint_after is not None:
                        time.sleep(args.sigint_after)
                        os.kill(p.pid, signal.SIGINT)
            closed[n] = time.monotonic()

        watchers = [threading.Thread(target=watch, args=item) for item in procs.items()]
        for w in watchers:
            w.start()
        until = time.monotonic() + 40.0  # a node gives up its exchange after 20 s
        while time.monotonic() < until and any(
            n not in finished and p.poll() is None for n, p in procs.items()
        ):
            time.sleep(0.02)
        for n, p in procs.items():
            start = finished.get(n, time.monotonic())
            try:
                p.wait(timeout=max(0.0, start + args.deadline - time.monotonic()))
                watchers[names.index(n)].join(timeout=5.0)
                dt = closed.get(n, time.monotonic()) - start if n in finished else None
                results.append((n, dt, logs[n]))
            except subprocess.TimeoutExpired:
                if os.environ.get(stacks.ENV) == "1":
                    stacks.capture(p.pid, out / f"round{i}_{n}.stacks.txt")
                p.kill()
                p.wait()
                results.append((n, None, logs[n]))
        for w in watchers:
            w.join(timeout=5.0)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--group", type=int, default=4, help="nodes per round (default 4)")
    parser.add_argument("--messages", type=int, default=20, help="per topic and node")
    parser.add_argument("--executor", choices=("events", "single"), default="events")
    parser.add_argument("--deadline", type=float, default=6.0, help="s to exit after finishing")
    parser.add_argument("--sigint-after", type=float, default=None)
    parser.add_argument("--hog", action="store_true", help="keep one core busy meanwhile")
    parser.add_argument("--out", type=Path, default=None, help="logs (default: a new tmp dir)")
    args = parser.parse_args(argv)
    if args.child:
        return child(args.child, args.messages)
    out = args.out or Path(tempfile.mkdtemp(prefix="servo_sim_teardown_"))
    out.mkdir(parents=True, exist_ok=True)
    hog = subprocess.Popen([sys.executable, "-c", HOG]) if args.hog else None
    stuck, slowest, exits = [], 0.0, 0
    try:
        for i in range(args.rounds):
            for name, dt, log in _round(i, args, out):
                if dt is None:
                    stuck.append(f"round {i} {name}: {log}")
                    print(f"round {i}: {name} did not finish or not exit (log {log})", flush=True)
                else:
                    exits += 1
                    slowest = max(slowest, dt)
                    log.unlink()
            if (i + 1) % 10 == 0:
                print(f"{i + 1} rounds, {exits} exits, slowest {slowest:.2f} s, "
                      f"load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    print(f"{args.executor}: {len(stuck)} of {exits + len(stuck)} nodes stuck, slowest exit "
          f"{slowest:.2f} s after finishing; logs in {out}")  # fmt: skip
    for s in stuck:
        print("  " + s)
    return 1 if stuck else 0


if __name__ == "__main__":
    sys.exit(main())
