"""``--foxglove [PORT]``: a Foxglove WebSocket server beside a run or a replay.

There is no ``foxglove_bridge`` among the PyPI ROS wheels, so this is a small one on
``foxglove-sdk``: every topic of the ROS domain is forwarded as the raw CDR bytes the
publisher sent, on a channel whose schema is the message definition (``ros2msg``, the text
MCAP files carry); ``/clock`` drives the server's time; the parameters of the run's nodes
are offered as ``/<node>.<name>`` with get and set, a set going through the node's own
validation exactly as ``servo-sim param set`` does (a refusal comes back as a status message
with the node's reason, the old value staying).
"""

from __future__ import annotations

import itertools
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from servo_sim.errors import ServoSimError
from servo_sim.paths import config_dir
from servo_sim.tools.foxglove_options import DEFAULT_PORT, LOOPBACK
from servo_sim.tools.foxglove_options import add_argument as add_argument  # its former home

#: Seconds a parameter request waits for the node's answer.
PARAMETER_TIMEOUT = 10.0
#: Seconds between two looks at the graph for topics not yet forwarded.
DISCOVERY_PERIOD = 0.5
#: On leaving, a bridge lagging behind a run forwards what its subscriptions still hold: until
#: it has forwarded as many messages per topic as the run's publication reports say were
#: published (a run), or until none arrived for DRAIN_QUIET s (a replay, which reports nothing);
#: at most DRAIN_TIMEOUT s, or DRAIN_STALL s with nothing new (a run whose node died never
#: reports), then it says which topics came short.
DRAIN_QUIET = 0.5
DRAIN_STALL = 5.0
DRAIN_TIMEOUT = 30.0
#: Messages taken per subscription in one round of the spin loop: a lagging bridge catches up
#: in bursts, and the executor still answers parameter calls and timers between them.
TAKE_BATCH = 100
#: Topics not forwarded: ROS's own logging and parameter traffic.
IGNORED_TOPICS = ("/rosout", "/parameter_events")
LAYOUT_DIR = "foxglove"


class BridgeError(ServoSimError, RuntimeError):
    """The bridge could not start (port in use) or a client it waited for never came."""


def layout_files() -> list[Path]:
    """The shipped Foxglove layouts (``config/foxglove/*.json``)."""
    return sorted((config_dir() / LAYOUT_DIR).glob("*.json"))


def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` definition of ``pkg/msg/Type`` with its dependencies (as in MCAP)."""
    from servo_sim.recording.bag_writer import TYPESTORE

    text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return text


def warn_if_exposed(host: str, what: str, exposes: str) -> None:
    """One line on stderr when a server is bound beyond loopback, saying what it exposes."""
    import ipaddress

    try:
        loopback = ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        loopback = host == "localhost"
    if not loopback:
        print(
            f"warning: {what} listens on {host}: anyone who can reach this machine can {exposes}",
            file=sys.stderr,
        )


#: What a bridge bound beyond loopback lets anyone do (its warning's words).
BRIDGE_EXPOSES = (
    "watch every topic of the run and set the parameters of its nodes (no password, no TLS)"
)


class FoxgloveBridge:
    """Foxglove server and ROS node in one private rclpy context; use as a context manager.

    ``topics`` (topic -> type) are subscribed at once, so a run started afterwards loses no
    sample; topics appearing later are found by polling the graph. ``wait_for_subscription``
    makes ``__enter__`` block until a client subscribed to each of those topics (a test, or a
    user who wants the whole run in the viewer).
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = LOOPBACK,
        topics: dict[str, str] | None = None,
        parameter_nodes: Iterable[str] = (),
        domain_id: int | None = None,
        wait_for_subscription: Iterable[str] = (),
        wait_timeout: float = 30.0,
        name: str = "servo-sim",
        report_nodes: Iterable[str] = (),
    ) -> None:
        self.port = port
        self.host = host
        self.topics = dict(topics or {})
        self.parameter_nodes = [n.lstrip("/") for n in parameter_nodes]
        self.domain_id = domain_id
        self.wait_for_subscription = set(wait_for_subscription)
        self.wait_timeout = wait_timeout
        self.name = name
        self.report_nodes = {n.lstrip("/") for n in report_nodes}
        self.reports: dict[str, dict[str, int]] = {}
        self.counts: dict[str, int] = {}
        self._channels: dict[str, Any] = {}
        self._subscribed: set[str] = set()
        self._subscribed_changed = threading.Condition()
        self._lock = threading.Lock()
        self._clients: dict[str, Any] = {}
        self._server: Any = None
        self._data_subscriptions: list[tuple[Any, Callable[[bytes], None]]] = []
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    def for_domain(self, domain_id: int) -> FoxgloveBridge:
        """This bridge on ``domain_id`` (what ``run_experiment``'s observer hook calls)."""
        self.domain_id = domain_id
        return self

    # -- lifetime ----------------------------------------------------------------------------------
    def __enter__(self) -> FoxgloveBridge:
        import foxglove
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        kwargs: dict[str, Any] = {"context": self.context}
        if self.domain_id is not None:
            kwargs["domain_id"] = self.domain_id
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)
        try:
            self.node = rclpy.create_node(
                "foxglove_bridge", context=self.context, start_parameter_services=False
            )
            # The SingleThreadedExecutor: with the EventsExecutor, parameter clients made
            # while it spins went unanswered in 2 of 4 loaded suite runs.
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self._fox_context = foxglove.Context()
            # Channels first: a client connecting now is told of all of them at once.
            pending = [self._channel(t, m) for t, m in self.topics.items()]
            try:
                self._server = foxglove.start_server(
                    name=self.name,
                    host=self.host,
                    port=self.port,
                    capabilities=[foxglove.Capability.Parameters, foxglove.Capability.Time],
                    server_listener=self,
                    supported_encodings=["cdr"],
                    context=self._fox_context,
                    asset_handler=_layout_asset,
                )
            except Exception as err:  # foxglove raises its own RuntimeError for a bound port
                raise BridgeError(
                    f"--foxglove: cannot listen on {self.host}:{self.port}: {err}"
                ) from err
            self.port = self._server.port
            warn_if_exposed(self.host, "the Foxglove bridge", BRIDGE_EXPOSES)
            for args in pending:
                if args is not None:
                    self._subscribe(*args)
            for node in self.parameter_nodes:  # made before the executor spins, never while
                self._client(node)
            if self.report_nodes:
                self._subscribe_reports()
            self.node.create_timer(DISCOVERY_PERIOD, self._discover)
            self._thread = threading.Thread(target=self._spin, name="foxglove-bridge", daemon=True)
            self._thread.start()
            self._wait_for_clients()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy

        if self._thread is not None and self._thread.is_alive():
            self._drain()
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._server is not None:
            self._server.stop()
            self._server = None
        from motor_sim.ros.executors import release

        node = getattr(self, "node", None)
        if node is not None:
            release(self.executor, node)  # no executor may hold a node that is destroyed
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def _drain(self) -> None:
        """Keep spinning until what was published is forwarded (see DRAIN_QUIET)."""
        give_up = time.monotonic() + DRAIN_TIMEOUT
        quiet_limit = DRAIN_STALL if self.report_nodes else DRAIN_QUIET
        seen, quiet_since = sum(self.counts.values()), time.monotonic()
        while time.monotonic() - quiet_since < quiet_limit and time.monotonic() < give_up:
            if self.report_nodes and not self.shortfall():
                return
            time.sleep(0.02)
            now = sum(self.counts.values())
            if now != seen:
                seen, quiet_since = now, time.monotonic()
        short = self.shortfall() if self.report_nodes else ""
        if short:
            print(
                f"warning: the Foxglove bridge forwarded fewer messages than were published: "
                f"{short}",
                file=sys.stderr,
            )

    def shortfall(self) -> str:
        """What is still to forward by the reports of ``report_nodes`` ('' once all is)."""
        from motor_sim.reports import summed_counts

        with self._lock:
            missing = sorted(self.report_nodes - set(self.reports))
            expected = summed_counts(self.reports)
        if missing:
            return f"no publication report yet from {', '.join(missing)}"
        short = [
            f"{topic} {self.counts[topic]} of {count}"
            for topic, count in sorted(expected.items())
            if topic in self.counts and self.counts[topic] < count
        ]
        return ", ".join(short)

    def _subscribe_reports(self) -> None:
        """Keep the publication reports: they say how many messages each topic must bring."""
        from diagnostic_msgs.msg import DiagnosticStatus

        from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, ReportError, parse_report

        def on_report(msg: Any) -> None:
            try:
                name, counts = parse_report(msg)
            except ReportError as err:
                self.node.get_logger().warning(f"{REPORT_TOPIC}: {err}")
                return
            with self._lock:
                self.reports[name.lstrip("/")] = counts

        self.node.create_subscription(DiagnosticStatus, REPORT_TOPIC, on_report, REPORT_QOS)

    @property
    def url(self) -> str:
        """The WebSocket URL a viewer opens."""
        return f"ws://{self.host}:{self.port}"

    def _spin(self) -> None:
        """One executor round (parameters, discovery, a message), then up to TAKE_BATCH queued
        messages of every subscription: one wake-up per burst keeps a bridge on a loaded
        machine in step."""
        from rclpy.executors import ExternalShutdownException

        from motor_sim.ros.rclpy_compat import queued

        try:
            while not self._stopping.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
                for subscription, on_message in self._data_subscriptions:
                    for data in itertools.islice(queued(subscription), TAKE_BATCH):
                        on_message(data)
        except ExternalShutdownException:
            pass

    def _wait_for_clients(self) -> None:
        deadline = time.monotonic() + self.wait_timeout
        with self._subscribed_changed:
            while not self.wait_for_subscription <= self._subscribed:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    missing = sorted(self.wait_for_subscription - self._subscribed)
                    raise BridgeError(
                        f"no Foxglove client subscribed to {', '.join(missing)} "
                        f"on {self.url} within {self.wait_timeout:g} s"
                    )
                self._subscribed_changed.wait(min(remaining, 0.1))

    # -- topics ------------------------------------------------------------------------------------
    def _forward(self, topic: str, msgtype: str) -> None:
        """A channel for ``topic`` and a raw subscription logging into it."""
        args = self._channel(topic, msgtype)
        if args is not None:
            self._subscribe(*args)

    def _channel(self, topic: str, msgtype: str) -> tuple[str, str, Any] | None:
        """The Foxglove channel of ``topic`` (None if it exists or is not forwarded)."""
        import foxglove

        if topic in self._channels or topic in IGNORED_TOPICS:
            return None
        schema = foxglove.Schema(
            name=msgtype, encoding="ros2msg", data=message_definition(msgtype).encode()
        )
        channel = foxglove.Channel(
            topic, schema=schema, message_encoding="cdr", context=self._fox_context
        )
        self._channels[topic] = channel
        self.counts[topic] = 0
        return topic, msgtype, channel

    def _subscribe(self, topic: str, msgtype: str, channel: Any) -> None:
        """A raw subscription of ``topic`` logging the CDR bytes into ``channel``."""
        from servo_sim.tools.replay import message_class, qos_for

        is_clock = topic == "/clock"

        def on_message(data: bytes) -> None:
            now = self._now_ns
            if is_clock:
                now = _clock_ns(data)
                self._now_ns = now
                self._server.broadcast_time(now)
            channel.log(bytes(data), log_time=now)
            self.counts[topic] += 1

        subscription = self.node.create_subscription(
            message_class(msgtype, topic), topic, on_message, qos_for(topic), raw=True
        )
        self._data_subscriptions.append((subscription, on_message))

    _now_ns = 0

    def _discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic not in self._channels and topic not in IGNORED_TOPICS and types:
                try:
                    self._forward(topic, types[0])
                except Exception as err:  # a type without Python classes: say so, go on
                    self.node.get_logger().warning(f"{topic}: not forwarded ({err})")
                    self._channels[topic] = None

    # -- ServerListener ----------------------------------------------------------------------------
    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._subscribed_changed:
            self._subscribed.add(channel.topic)
            self._subscribed_changed.notify_all()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None

    def on_get_parameters(
        self, client: Any, param_names: list[str], request_id: str | None = None
    ) -> list[Any]:
        wanted, unknown = _by_node(param_names, self.parameter_nodes)
        if unknown:
            self._status(self._not_offered(unknown))
        out = []
        for node, names in wanted.items():
            values = self._get(node, names)
            got = {p.name for p in values}
            missing = [n for n in names or () if f"/{node}.{n}" not in got]
            if missing:
                shown = ", ".join(repr(n[:80]) for n in missing[:5])
                self._status(f"{node} has no parameter {shown} (or it did not answer)")
            out += values
        return out

    def on_set_parameters(
        self, client: Any, parameters: list[Any], request_id: str | None = None
    ) -> list[Any]:
        """Each change as ``servo-sim param set`` makes it; a name the bridge does not offer,
        a value no parameter can hold or the node's refusal comes back as a warning status,
        the old value staying. The answer holds the current values of the named parameters."""
        out = []
        changes: dict[str, list[tuple[str, Any]]] = {}
        unknown = []
        for p in parameters:
            node, _, name = p.name.lstrip("/").partition(".")
            if node in self.parameter_nodes and name:
                changes.setdefault(node, []).append((name, p.get_value()))
            else:
                unknown.append(p.name)
        if unknown:
            self._status(self._not_offered(unknown))
        for node, items in changes.items():
            for name, value in items:
                reason = self.set_parameter(node, name, value)
                if reason is not None:
                    self._status(reason)
            out.extend(self._get(node, [name for name, _ in items]))
        return out

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        """Nothing to start: values go out on every get and after every set (the SDK sends them
        to the clients subscribed to them)."""
        return None

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        return None

    def _not_offered(self, names: list[str]) -> str:
        shown = ", ".join(repr(n[:80]) for n in names[:5]) + (" ..." if len(names) > 5 else "")
        offered = ", ".join(f"/{n}.<name>" for n in self.parameter_nodes) or "none"
        return f"no parameter {shown} on this bridge (it offers {offered})"

    def _status(self, message: str) -> None:
        """A warning status to the clients (one line; nothing once the server stopped)."""
        import foxglove

        server = self._server
        if server is not None:
            server.publish_status(message, foxglove.StatusLevel.Warning)

    # -- parameters --------------------------------------------------------------------------------
    def _client(self, node: str) -> Any:
        from rclpy.parameter_client import AsyncParameterClient

        with self._lock:
            if node not in self._clients:
                self._clients[node] = AsyncParameterClient(self.node, f"/{node}")
            return self._clients[node]

    def _call(self, request: Callable[[], Any]) -> Any:
        """The answer to ``request()`` (sent again while unanswered), or None after the timeout."""
        from motor_sim.ros.service_calls import call_resending

        answered = threading.Event()

        def send() -> Any:
            future = request()
            future.add_done_callback(lambda _: answered.set())
            return future

        def wait(futures: list[Any], until: float) -> None:
            answered.wait(max(until - time.monotonic(), 0.0))

        return call_resending(send, wait, PARAMETER_TIMEOUT)

    def _get(self, node: str, names: list[str] | None) -> list[Any]:
        """Current values of ``names`` (all when None) of ``node`` as Foxglove parameters."""
        from rclpy.parameter import parameter_value_to_python

        client = self._client(node)
        if not client.services_are_ready():
            return []
        if names is None:
            listed = self._call(client.list_parameters)
            if listed is None:
                return []
            names = sorted(n for n in listed.result.names if n != "use_sim_time")
        answer = self._call(lambda: client.get_parameters(names))
        if answer is None:
            return []
        return [
            _fox_parameter(f"/{node}.{name}", parameter_value_to_python(v))
            for name, v in zip(names, answer.values, strict=False)
            if v.type != 0
        ]

    def set_parameter(self, node: str, name: str, value: Any) -> str | None:
        """Set one parameter as ``servo-sim param set`` does; None, or the refusal line."""
        from servo_sim.tools.param import ParamToolError, coerced_parameter, format_value

        if value is None:  # an unset value would undeclare the parameter
            return f"{node} {name}: a value is needed"
        client = self._client(node)
        current = self._call(lambda: client.get_parameters([name]))
        if current is None or not current.values or current.values[0].type == 0:
            return f"{node} has no parameter {name[:80]!r}"
        try:
            param, value = coerced_parameter(name, value, current.values[0].type)
        except (ParamToolError, OverflowError) as err:
            return f"{node} {name}: {err}"
        result = self._call(lambda: client.set_parameters([param]))
        if result is None:
            return f"{node} did not answer within {PARAMETER_TIMEOUT:g} s"
        if result.results[0].successful:
            return None
        return f"{node} rejected {name} = {format_value(value)}: {result.results[0].reason}"


def _by_node(
    param_names: list[str], nodes: list[str]
) -> tuple[dict[str, list[str] | None], list[str]]:
    """Requested ``/<node>.<name>`` grouped by node (an empty request means everything), and
    the names that are not of that form for one of ``nodes``."""
    if not param_names:
        return dict.fromkeys(nodes), []
    out: dict[str, list[str] | None] = {}
    unknown = []
    for full in param_names:
        node, _, name = full.lstrip("/").partition(".")
        if node in nodes and name:
            names = out.setdefault(node, [])
            assert names is not None
            names.append(name)
        else:
            unknown.append(full)
    return out, unknown


def _fox_parameter(name: str, value: Any) -> Any:
    import foxglove

    if isinstance(value, float):
        return foxglove.Parameter(name, value=value, type=foxglove.ParameterType.Float64)
    if isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        return foxglove.Parameter(name, value=value, type=foxglove.ParameterType.Float64Array)
    return foxglove.Parameter(name, value=list(value) if isinstance(value, tuple) else value)


def _clock_ns(data: bytes) -> int:
    """Nanoseconds of a CDR ``rosgraph_msgs/Clock`` (4-byte header, int32 sec, uint32 nanosec)."""
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nanosec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nanosec


def _layout_asset(uri: str) -> bytes | None:
    """``layouts/<name>.json``: the shipped Foxglove layouts, for clients that fetch assets."""
    for path in layout_files():
        if uri.rstrip("/").endswith(f"layouts/{path.name}"):
            return path.read_bytes()
    return None


def announce(bridge: FoxgloveBridge) -> None:
    """Tell the user where to point the viewer and which layouts to import."""
    layouts = ", ".join(str(p) for p in layout_files())
    print(f"Foxglove bridge on {bridge.url} (layouts: {layouts})", file=sys.stderr)


def bridge_observer(exp: Any, port: int, host: str = LOOPBACK) -> Any:
    """``run_experiment``'s observer: a bridge on the run's domain with its topics and nodes."""
    from servo_sim.experiment.topology import plant_and_drivers, recorded_topics
    from servo_sim.results import rundir as run_files

    def observer(domain_id: int) -> FoxgloveBridge:
        bridge = _AnnouncedBridge(
            port,
            host,
            topics=recorded_topics(exp, run_files.plant_outputs(exp)),
            parameter_nodes=plant_and_drivers(exp),
            domain_id=domain_id,
            report_nodes=plant_and_drivers(exp),
        )
        return bridge

    return observer


class _AnnouncedBridge(FoxgloveBridge):
    """A bridge that says where it listens once it does."""

    def __enter__(self) -> FoxgloveBridge:
        super().__enter__()
        announce(self)
        return self
