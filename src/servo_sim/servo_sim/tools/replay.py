"""``servo-sim replay BAG``: republish a recorded bag on its topics with the recorded timing.

Bag log times are simulation time (see docs/recording.md), so the wall delay between two messages
is their log-time difference divided by ``--rate`` (``--rate 0``: as fast as possible). ``/clock``
carries the log time so nodes with ``use_sim_time`` follow the replay: the bag's own ``/clock``
messages when it has them, otherwise a ``rosgraph_msgs/Clock`` synthesised at each new log time.

The bag is validated with :func:`servo_sim.recording.bag_reader.read_bag` before anything is
published, then read with rosbags' ``AnyReader`` and the raw CDR bytes are published unchanged
(rclpy's ``Publisher.publish`` takes ``bytes`` as a serialized message). QoS: reliable,
keep-all, volatile; the publication report topic keeps its transient_local ``REPORT_QOS``.

Exit codes: 0 done (also Ctrl-C ending ``--loop``); 1 subscribers stopped acknowledging (the
keep-all history stayed full for 30 s); 2 a user error (not a bag, truncated bag, no
expected topics, unknown ``--topics`` entry, no subscribers within ``--wait-timeout``), one line
on stderr, nothing published; 130 interrupted (without ``--loop``); 143 SIGTERM and 129 SIGHUP,
with or without ``--loop`` (they take Ctrl-C's path: :mod:`servo_sim.termination`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import math
import signal
import sys
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from servo_sim import termination
from servo_sim.cli_options import domain_id, non_negative_float, non_negative_int, positive_float
from servo_sim.errors import INTERRUPTED, ServoSimError
from servo_sim.tools.foxglove_bridge import BridgeError

USER_ERROR = 2
MAX_DOMAIN_ID = 232
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
SYNTHETIC_CLOCK = "/clock (synthesised)"
STALL_TIMEOUT = 30.0  # s without an acknowledgement before a full writer history is an error
STALLED = 1


class ReplayError(ServoSimError):
    """A user error: printed as one line, exit code 2."""


class ReplayStalledError(RuntimeError):
    """Subscribers stopped acknowledging: printed as one line, exit code 1."""


@dataclass(frozen=True)
class ReplayPlan:
    """What :func:`replay` will publish, decided before the ROS graph is joined.

    Attributes
    ----------
    bag
        The bag as given.
    source
        What AnyReader opens (the directory, or its storage file when metadata.yaml is missing).
    topics
        Topic -> message type of every replayed topic, bag order.
    synthesise_clock
        True when ``/clock`` is made from the log times (the bag has no ``/clock``).
    """

    bag: Path
    source: Path
    topics: dict[str, str]
    synthesise_clock: bool


@dataclass
class ReplayResult:
    """Messages published per topic (``SYNTHETIC_CLOCK`` for the made-up clock) and loops run."""

    counts: Counter[str] = field(default_factory=Counter)
    loops: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    #: the signal that interrupted it (SIGINT, SIGTERM, SIGHUP), when known
    signum: int | None = None

    def summary(self, bag: Path) -> str:
        per_topic = ", ".join(f"{t} {n}" for t, n in sorted(self.counts.items())) or "nothing"
        loops = f", {self.loops} loops" if self.loops != 1 else ""
        note = f" ({termination.describe(self.signum)})" if self.interrupted else ""
        return (
            f"replayed {bag}: {sum(self.counts.values())} messages ({per_topic}) "
            f"in {self.wall_s:.2f} s{loops}{note}"
        )


def add_subparser(subparsers: Any) -> None:
    """Add ``replay`` to an argparse subparsers object (``func`` = :func:`run`)."""
    p = subparsers.add_parser(
        "replay",
        help="republish a recorded bag with its timing and /clock",
        description="Republish a recorded bag on its topics with the recorded timing and /clock.",
    )
    p.add_argument("bag", help="bag directory (or its .mcap / .db3 file)")
    p.add_argument(
        "--rate",
        type=non_negative_float,
        default=1.0,
        help="simulation seconds per wall second (default 1; 0 = as fast as possible)",
    )
    p.add_argument(
        "--topics", nargs="+", metavar="T", default=None, help="replay only these topics"
    )
    p.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    p.add_argument(
        "--clock",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="publish /clock: the bag's own, else synthesised from log times (default: on)",
    )
    p.add_argument(
        "--wait-subscribers",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="before starting, wait until every publisher has N matched subscribers (default 0)",
    )
    p.add_argument(
        "--wait-timeout",
        type=positive_float,
        default=30.0,
        help="seconds to wait for --wait-subscribers (default 30)",
    )
    p.add_argument(
        "--domain-id",
        type=domain_id,
        default=None,
        help="ROS domain id (default: ROS_DOMAIN_ID of the environment, else 0)",
    )
    from servo_sim.tools import foxglove_options

    foxglove_options.add_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``servo-sim replay``: returns the exit code, never raises a user error."""
    try:
        _check_options(args)
        plan = plan_replay(args.bag, args.topics, clock=args.clock)
        with _bridge(args, plan):
            result = replay(
                plan,
                rate=args.rate,
                loop=args.loop,
                # The bridge is a subscriber: wait for it, or the first messages go to nobody.
                wait_subscribers=max(
                    args.wait_subscribers, 0 if getattr(args, "foxglove", None) is None else 1
                ),
                wait_timeout=args.wait_timeout,
                domain_id=args.domain_id,
            )
    except (ReplayError, ValueError, BridgeError) as err:  # ValueError: a BagError
        print(f"servo-sim replay: {err}", file=sys.stderr)
        return USER_ERROR
    except ReplayStalledError as err:
        print(f"servo-sim replay: {err}", file=sys.stderr)
        return STALLED
    print(result.summary(plan.bag))
    return exit_code(result, args.loop)


def exit_code(result: ReplayResult, loop: bool) -> int:
    """0, or the code of the signal that interrupted the replay: Ctrl-C ends a ``--loop``
    normally (0), SIGTERM and SIGHUP never do (143, 129)."""
    if not result.interrupted:
        return 0
    if result.signum in (None, signal.SIGINT):
        return 0 if loop else INTERRUPTED
    return termination.exit_code(result.signum)


def _bridge(args: argparse.Namespace, plan: ReplayPlan) -> Any:
    """The Foxglove bridge of ``--foxglove`` over the replayed topics, else nothing."""
    from servo_sim.tools.foxglove_bridge import FoxgloveBridge, announce

    if getattr(args, "foxglove", None) is None:
        return contextlib.nullcontext()
    topics = dict(plan.topics)
    topics.setdefault("/clock", "rosgraph_msgs/msg/Clock")
    bridge = FoxgloveBridge(
        args.foxglove, args.foxglove_host, topics=topics, domain_id=args.domain_id
    )

    @contextlib.contextmanager
    def announced() -> Iterator[FoxgloveBridge]:
        with bridge:
            announce(bridge)
            yield bridge

    return announced()


def _check_options(args: argparse.Namespace) -> None:
    if not (args.rate >= 0 and math.isfinite(args.rate)):
        raise ReplayError(f"--rate must be >= 0 (0 = as fast as possible), got {args.rate}")
    if args.wait_subscribers < 0:
        raise ReplayError(f"--wait-subscribers must be >= 0, got {args.wait_subscribers}")
    if not (args.wait_timeout > 0 and math.isfinite(args.wait_timeout)):
        raise ReplayError(f"--wait-timeout must be > 0 s, got {args.wait_timeout}")
    if args.domain_id is not None and not 0 <= args.domain_id <= MAX_DOMAIN_ID:
        raise ReplayError(f"--domain-id must be in 0..{MAX_DOMAIN_ID}, got {args.domain_id}")


def plan_replay(
    bag: str | Path, topics: Sequence[str] | None = None, *, clock: bool = True
) -> ReplayPlan:
    """Validate the bag and the topic selection; nothing touches the ROS graph.

    Parameters
    ----------
    bag
        Bag directory, ``.mcap`` or ``.db3``.
    topics
        Topics to replay (a missing leading ``/`` is added); None: every topic of the bag.
    clock
        Whether ``/clock`` is published: the bag's ``/clock`` is then replayed even when
        ``topics`` omits it, or, if the bag has none, one is synthesised. Without ``clock``,
        ``/clock`` is replayed only when named in ``topics``.

    Raises
    ------
    BagError
        From :func:`read_bag`: missing path, not a bag, corrupt, none of the expected topics.
    ReplayError
        A truncated bag, an unknown topic, a message type without a Python message class, or no
        message on the selected topics.
    """
    bag = Path(bag)
    from servo_sim.recording.bag_reader import read_bag  # numpy and rosbags: not for --help

    run = read_bag(bag)  # one-line BagError naming the file for every unreadable bag
    source = _source(bag)
    if run.truncated and source.suffix == ".mcap" and not _rosbags_can_open(source):
        raise ReplayError(
            f"{source}: truncated bag (recorder killed or file cut); it can be exported but not "
            "replayed"
        )
    available = dict(run.topic_types)
    if topics is None:
        chosen = [t for t in available if t != CLOCK_TOPIC or clock]
    else:
        chosen = []
        for name in topics:
            topic = name if name.startswith("/") else f"/{name}"
            if topic not in available:
                raise ReplayError(
                    f"topic {topic!r} is not in bag {bag} (topics: {', '.join(sorted(available))})"
                )
            if topic not in chosen:
                chosen.append(topic)
        if clock and CLOCK_TOPIC in available and CLOCK_TOPIC not in chosen:
            chosen.append(CLOCK_TOPIC)
    selected = {t: available[t] for t in available if t in chosen}
    for topic, msgtype in selected.items():
        message_class(msgtype, topic)
    counts = _message_counts(source, selected)
    if not any(counts.values()):
        raise ReplayError(f"{bag}: no messages on the selected topics ({', '.join(selected)})")
    return ReplayPlan(
        bag=bag,
        source=source,
        topics=selected,
        synthesise_clock=clock and CLOCK_TOPIC not in available,
    )


def _source(bag: Path) -> Path:
    """The directory when it has metadata.yaml, else its one storage file (read_bag checked)."""
    if bag.is_file() or (bag / "metadata.yaml").exists():
        return bag
    return sorted([*bag.glob("*.mcap"), *bag.glob("*.db3")])[0]


def _rosbags_can_open(source: Path) -> bool:
    from rosbags.highlevel import AnyReader

    from servo_sim.recording.bag_reader import jazzy_typestore

    try:
        with AnyReader([source], default_typestore=jazzy_typestore()):
            return True
    except Exception:  # rosbags raises several unrelated types for a cut file
        return False


def _message_counts(source: Path, topics: dict[str, str]) -> dict[str, int]:
    from rosbags.highlevel import AnyReader

    from servo_sim.recording.bag_reader import jazzy_typestore

    with AnyReader([source], default_typestore=jazzy_typestore()) as reader:
        counts = dict.fromkeys(topics, 0)
        for c in reader.connections:
            if c.topic in counts:
                counts[c.topic] += c.msgcount
    return counts


def message_class(msgtype: str, topic: str = "") -> type:
    """The rclpy message class of ``pkg/msg/Type``; ReplayError naming the topic if missing."""
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as err:
        raise ReplayError(
            f"topic {topic!r}: message type {msgtype!r} is not installed for Python"
        ) from err


def qos_for(topic: str) -> Any:
    """Reliable, keep-all, volatile; the publication report keeps its transient_local QoS."""
    from motor_sim.ros.qos import RELIABLE_ALL
    from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC

    if topic == REPORT_TOPIC:
        return REPORT_QOS
    return RELIABLE_ALL


def _messages(source: Path, topics: dict[str, str]) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log time ns, CDR bytes) of the selected topics in log-time order."""
    from rosbags.highlevel import AnyReader

    from servo_sim.recording.bag_reader import jazzy_typestore

    with AnyReader([source], default_typestore=jazzy_typestore()) as reader:
        wanted = [c for c in reader.connections if c.topic in topics]
        for connection, log_time, data in reader.messages(connections=wanted):
            yield connection.topic, log_time, bytes(data)


def replay(
    plan: ReplayPlan,
    *,
    rate: float = 1.0,
    loop: bool = False,
    wait_subscribers: int = 0,
    wait_timeout: float = 30.0,
    domain_id: int | None = None,
) -> ReplayResult:
    """Publish the messages of ``plan`` on a private rclpy context.

    Parameters
    ----------
    rate
        Simulation seconds per wall second; 0 publishes as fast as possible.
    loop
        Start over at the end until Ctrl-C (KeyboardInterrupt), which ends the replay normally.
    wait_subscribers
        Wait (at most ``wait_timeout`` s) until every publisher has this many matched
        subscribers before the first message.
    domain_id
        ROS domain id; None: the environment's.

    Returns
    -------
    ReplayResult
        Counts per topic; ``interrupted`` when Ctrl-C ended it.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    context = Context()
    kwargs: dict[str, Any] = {"context": context}
    if domain_id is not None:
        kwargs["domain_id"] = domain_id
    # No rclpy signal handler: Ctrl-C stays a KeyboardInterrupt that ends the loop cleanly.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    result = ReplayResult()
    node = None
    try:
        node = rclpy.create_node(
            "servo_sim_replay", context=context, start_parameter_services=False
        )
        publishers = {
            topic: node.create_publisher(message_class(msgtype, topic), topic, qos_for(topic))
            for topic, msgtype in plan.topics.items()
        }
        clock_pub = (
            node.create_publisher(Clock, CLOCK_TOPIC, qos_for(CLOCK_TOPIC))
            if plan.synthesise_clock
            else None
        )
        everyone = [*publishers.values(), *([clock_pub] if clock_pub else [])]
        start = time.monotonic()
        try:
            if wait_subscribers:
                _wait_for_subscribers(everyone, wait_subscribers, wait_timeout)
            start = time.monotonic()
            while True:
                _play_once(plan, publishers, clock_pub, rate, result)
                result.loops += 1
                if not loop:
                    break
        except KeyboardInterrupt:
            result.interrupted = True
            result.signum = termination.received()  # SIGTERM and SIGHUP come this way too
        result.wall_s = time.monotonic() - start
        if not result.interrupted:
            # Reliable delivery: wait for the acknowledgements before the writers go away.
            for pub in everyone:
                if not pub.wait_for_all_acked(Duration(seconds=10)):
                    print(
                        f"servo-sim replay: warning: not every subscriber of {pub.topic_name} "
                        "acknowledged within 10 s",
                        file=sys.stderr,
                    )
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return result


def _wait_for_subscribers(publishers: list[Any], n: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        short = [p for p in publishers if p.get_subscription_count() < n]
        if not short:
            return
        if time.monotonic() > deadline:
            p = short[0]
            raise ReplayError(
                f"topic {p.topic_name!r} has {p.get_subscription_count()} matched subscribers, "
                f"not {n}, after {timeout:g} s (--wait-subscribers)"
            )
        time.sleep(0.01)


def _play_once(
    plan: ReplayPlan,
    publishers: dict[str, Any],
    clock_pub: Any,
    rate: float,
    result: ReplayResult,
) -> None:
    from rosgraph_msgs.msg import Clock

    t0_log: int | None = None
    t0_wall = time.monotonic()
    last_clock: int | None = None
    for topic, log_time, data in _messages(plan.source, plan.topics):
        if t0_log is None:
            t0_log = log_time
        if rate > 0:
            delay = t0_wall + (log_time - t0_log) * 1e-9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        if clock_pub is not None and log_time != last_clock:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(log_time, 1_000_000_000)
            clock_pub.publish(msg)
            result.counts[SYNTHETIC_CLOCK] += 1
            last_clock = log_time
        _publish(publishers[topic], data)
        result.counts[topic] += 1


def _publish(publisher: Any, data: bytes) -> None:
    """Publish, waiting while a slow subscriber keeps the keep-all writer history full.

    With reliable keep-all QoS, Fast DDS refuses a write (rclpy raises RCLError, a RuntimeError)
    once the unacknowledged history reaches its resource limit; that is back-pressure, not a
    failure, so wait for acknowledgements and retry, for at most ``STALL_TIMEOUT`` s.
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + STALL_TIMEOUT
    while True:
        try:
            publisher.publish(data)
            return
        except RuntimeError as err:
            if time.monotonic() > deadline:
                raise ReplayStalledError(
                    f"topic {publisher.topic_name!r}: subscribers acknowledged nothing for "
                    f"{STALL_TIMEOUT:g} s ({' '.join(str(err).split())})"
                ) from err
            publisher.wait_for_all_acked(Duration(seconds=0.05))
