"""Recorder node: writes the serialized messages of a run into a rosbag2 bag with ``rosbags``.

There is no rosbag2 (C++) in the venv, so this node subscribes with ``raw=True`` (rclpy hands over
the CDR bytes, exactly what rosbag2 stores) and writes them with ``rosbags.rosbag2.Writer``.

The log timestamp of each message is *simulation* time: for types whose first field is a
``std_msgs/Header`` or a ``builtin_interfaces/Time`` (Clock, JointState, Vector3Stamped, ...) it is
read straight from the CDR bytes, for all others it is the latest ``/clock`` time received.

Derived topics: with ``state_topic`` set (``/motor/state``, as every run sets it), the plant's
contract topics among ``topics`` (/clock, /joint_states, /motor/tach_voltage, /motor/voltage,
/motor/current) are not subscribed but written from each state message, packed by
:class:`motor_sim.ros.contract_wire.ContractBytes`, the plant's own packer: the bag holds the same
bytes as if they had crossed the wire, and the loop publishes one message per step instead of
five. ``batched_topics`` (/motor/state and the controllers' signals, as every run sets them) are
taken in rows from ``<topic>/batch`` (:mod:`motor_sim.ros.batches`), one delivery per 20 steps,
and written one message per row.

Finishing: when every node in ``wait_for`` has published its publication report
(:mod:`motor_sim.reports`) and every recorded topic has at least the reported number of
messages, the bag is closed and one JSON line is printed on stdout::

    {"event": "recorder_finished", "reason": "complete", "complete": true, "counts": {...},
     "missing": {}, "missing_reports": [], "bag": "<output>"}

Exit codes: 0 complete or stopped by SIGINT/SIGTERM, 3 ``finish_timeout`` expired with messages
missing, 2 invalid parameters (nothing written).

Loss on SIGKILL: rosbags' MCAP writer keeps the open chunk in memory until it exceeds 1 MiB (a
fixed threshold, no option), which at lockstep rates is several seconds of data; its SQLite
writer commits only on close. A timer therefore closes the pending chunk (mcap) or commits
(sqlite3) and flushes the file every ``FLUSH_PERIOD`` seconds, so a SIGKILL loses at most that
much; :func:`servo_sim.recording.bag_reader.read_bag` recovers the complete chunks of such a bag.
"""

from __future__ import annotations

import importlib
import json
import signal
import struct
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rosbags.interfaces import Nodetype
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from motor_sim import nodes, run_events
from motor_sim.ros import participant_teardown, qos, teardown, wire
from motor_sim.ros.batches import batch_topic, read_rows
from motor_sim.ros.contract_wire import ContractBytes
from motor_sim.ros.executors import spinning
from motor_sim.ros.rclpy_compat import queued
from motor_sim.ros.reports import (
    REPORT_QOS,
    REPORT_TOPIC,
    REPORT_TYPE,
    ReportError,
    parse_report,
    summed_counts,
)
from motor_sim.topics import CLOCK, DERIVED_FROM_STATE, DIAGNOSTICS, MESSAGE_TYPES, STATE
from servo_sim.errors import USER_ERRORS, ServoSimError
from servo_sim.recording import rosbags_compat

TYPESTORE: Typestore = get_typestore(Stores.ROS2_JAZZY)

# Topics the recorder knows besides the motor_sim contract.
EXTRA_TYPES = {
    REPORT_TOPIC: REPORT_TYPE,
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

# Data topics: never drop (reliable, keep-all); volatile because only live data is recorded.
DATA_QOS = qos.RELIABLE_ALL

FLUSH_PERIOD = 0.5  # s of wall time between chunk closes / commits: bounds the loss on SIGKILL
BATCH_PAUSE = 0.002  # s the loop sleeps after draining a burst, so the next one is larger
CHECK_PERIOD = 0.05  # s of wall time between checks of the finishing condition

EXIT_OK = 0
EXIT_BAD_PARAMETERS = 2
EXIT_INCOMPLETE = 3

_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_CDR_LE = b"\x00\x01"  # encapsulation kind CDR_LE (the 2 bytes after it are options)

STAMPED_FIRST_FIELDS = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def has_leading_stamp(msgtype: str, typestore: Typestore = TYPESTORE) -> bool:
    """Whether the first field of ``msgtype`` is a Header or a Time (so a stamp at CDR offset 4)."""
    _, fields = typestore.fielddefs[msgtype]
    if not fields:
        return False
    _, (nodetype, typename) = fields[0]
    return nodetype == Nodetype.NAME and typename in STAMPED_FIRST_FIELDS


def _time_ns(time: Any) -> int:
    return int(time.sec) * 1_000_000_000 + int(time.nanosec)


def leading_stamp_ns(
    data: bytes | memoryview, msgtype: str, typestore: Typestore = TYPESTORE
) -> int:
    """Stamp (ns) of a message whose first field is a Header or Time, from its CDR bytes.

    Little-endian CDR (what Fast DDS sends): int32 sec at byte 4, uint32 nanosec at byte 8, right
    after the 4-byte encapsulation header; both are 4-aligned so CDR inserts no padding. Any other
    encapsulation is deserialized.
    """
    if data[:2] == _CDR_LE:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        return sec * 1_000_000_000 + nanosec
    msg = typestore.deserialize_cdr(bytes(data), msgtype)
    first = getattr(msg, typestore.fielddefs[msgtype][1][0][0])
    return _time_ns(getattr(first, "stamp", first))


class RecorderConfigError(ServoSimError, ValueError):
    """A recorder parameter that is missing, malformed or inconsistent (exit 2, nothing written)."""


def known_types(extra_topics: list[str], extra_types: list[str]) -> dict[str, str]:
    """Topic -> type table: motor_sim's contract, the recorder's extras, then user additions."""
    if len(extra_topics) != len(extra_types):
        raise RecorderConfigError(
            f"extra_topics ({len(extra_topics)}) and topic_types ({len(extra_types)}) "
            "must be parallel arrays of the same length"
        )
    table = {**MESSAGE_TYPES, **EXTRA_TYPES}
    for topic, msgtype in zip(extra_topics, extra_types, strict=True):
        if msgtype not in TYPESTORE.fielddefs:
            raise RecorderConfigError(f"{topic}: type {msgtype!r} is not in the Jazzy typestore")
        table[topic] = msgtype
    return table


def message_class(msgtype: str) -> type:
    """rclpy message class of ``pkg/msg/Type``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class Recorder(Node):
    """Records the configured topics into one bag; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(nodes.RECORDER, **kwargs)
        params = self._declare_parameters()
        output = Path(params["output"])
        topics = list(params["topics"])
        storage = str(params["storage"])
        self.wait_for = frozenset(params["wait_for"])
        self.finish_timeout = float(params["finish_timeout"])
        state_topic = str(params["state_topic"])
        table = known_types(list(params["extra_topics"]), list(params["topic_types"]))

        if not str(output) or str(output) == ".":
            raise RecorderConfigError("parameter 'output' (bag directory to create) is required")
        if output.exists():
            raise RecorderConfigError(f"output {output} exists already; refusing to overwrite it")
        if storage not in ("mcap", "sqlite3"):
            raise RecorderConfigError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
        if unknown := [t for t in topics if t not in table]:
            raise RecorderConfigError(
                f"unknown topics {unknown}: add them with extra_topics/topic_types "
                f"(known: {sorted(table)})"
            )
        if REPORT_TOPIC not in topics:
            topics.append(REPORT_TOPIC)
        if len(set(topics)) != len(topics):
            raise RecorderConfigError(f"topics lists a topic twice: {topics}")
        if state_topic and table.get(state_topic) != MESSAGE_TYPES[STATE]:
            raise RecorderConfigError(
                f"state_topic {state_topic!r} must carry {MESSAGE_TYPES[STATE]} "
                f"(the plant's {STATE})"
            )
        derived = [t for t in topics if state_topic and t in DERIVED_FROM_STATE]
        batched = list(params["batched_topics"])
        if wrong := [t for t in batched if table.get(t) != MESSAGE_TYPES[STATE]]:
            raise RecorderConfigError(
                f"batched_topics {wrong} must be known topics carrying named values "
                f"({MESSAGE_TYPES[STATE]}, as {STATE} and /<controller>/signals do)"
            )

        self.output = output
        self.counts = dict.fromkeys(topics, 0)
        self.reports: dict[str, dict[str, int]] = {}
        self.clock_ns = 0
        self.done: Future = Future()
        self._data: list[tuple[Any, Callable[[bytes], None]]] = []
        self._deadline: float | None = None
        self._writer: Writer | None = Writer(
            output,
            version=Writer.VERSION_LATEST,
            storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3,
        )
        self._writer.open()
        try:
            for topic in topics:
                if topic not in derived and topic != state_topic and topic not in batched:
                    self._subscribe(topic, table[topic])
            if state_topic and (derived or state_topic in topics):
                self._subscribe_bundles(
                    state_topic, derived, state_topic in topics, table, state_topic in batched
                )
            for topic in batched:
                if topic != state_topic and topic in topics:
                    self._subscribe_bundles(topic, [], True, table, batched=True)
        except BaseException:
            self._writer.abort()
            raise
        self.create_timer(FLUSH_PERIOD, self._flush)
        self.create_timer(CHECK_PERIOD, self._check_finished)
        self.get_logger().info(
            f"recording {len(topics)} topics to {output} ({storage}), waiting for "
            f"{sorted(self.wait_for) or 'nothing (stop with SIGINT)'}"
        )

    def _declare_parameters(self) -> dict[str, Any]:
        """Declare the parameters and return their values (unset string arrays -> [])."""
        declared = self.declare_parameters(
            "",
            [
                ("output", "", _describe("bag directory to create; refused if it exists")),
                (
                    "topics",
                    sorted(MESSAGE_TYPES),
                    _describe(
                        "topics to record; each must be in motor_sim.topics.MESSAGE_TYPES, the "
                        "recorder's extras (/servo_sim/publication_report, /diagnostics) or "
                        "extra_topics; the publication report topic is always recorded"
                    ),
                ),
                (
                    "extra_topics",
                    Parameter.Type.STRING_ARRAY,
                    _describe("topic names not in the known table, parallel to topic_types"),
                ),
                (
                    "topic_types",
                    Parameter.Type.STRING_ARRAY,
                    _describe("message types (pkg/msg/Type) of extra_topics, parallel array"),
                ),
                ("storage", "mcap", _describe("rosbag2 storage plugin: 'mcap' or 'sqlite3'")),
                (
                    "batched_topics",
                    Parameter.Type.STRING_ARRAY,
                    _describe(
                        "named-value bundle topics (/motor/state, /<controller>/signals) taken "
                        "in rows from <topic>/batch and written one message per row, as the "
                        "per-step messages (motor_sim.ros.batches)"
                    ),
                ),
                (
                    "state_topic",
                    "",
                    _describe(
                        "the plant's one-message state topic (/motor/state): when set, the "
                        "contract topics it carries (motor_sim.topics.DERIVED_FROM_STATE) are "
                        "written from it instead of subscribed; empty: every topic subscribed"
                    ),
                ),
                (
                    "wait_for",
                    Parameter.Type.STRING_ARRAY,
                    _describe(
                        "node names whose publication reports must arrive before finishing; "
                        "empty: record until SIGINT/SIGTERM"
                    ),
                ),
                (
                    "finish_timeout",
                    10.0,
                    ParameterDescriptor(
                        description="s to wait for missing messages after the last awaited "
                        "report before giving up",
                        floating_point_range=[
                            FloatingPointRange(from_value=0.0, to_value=3600.0, step=0.0)
                        ],
                    ),
                ),
            ],
        )
        return {
            p.name: ([] if p.value is None and p.name != "output" else p.value) for p in declared
        }

    def _subscribe(self, topic: str, msgtype: str) -> None:
        conn = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
        write = self._writer.write
        counts = self.counts
        callback: Callable[[bytes], None]
        if topic == REPORT_TOPIC:
            callback = partial(self._on_report, conn)
            qos = REPORT_QOS
        elif has_leading_stamp(msgtype):
            is_clock = msgtype == "rosgraph_msgs/msg/Clock"
            unpack = _STAMP.unpack_from

            def callback(data: bytes) -> None:
                # The hot path: two slices, one unpack, one write; no deserialization.
                if data[:2] == _CDR_LE:
                    sec, nanosec = unpack(data, 4)
                    stamp = sec * 1_000_000_000 + nanosec
                else:
                    stamp = leading_stamp_ns(data, msgtype)
                stamp = max(stamp, 0)  # rosbag2 log times are unsigned
                if is_clock:
                    self.clock_ns = stamp
                write(conn, stamp, data)
                counts[topic] += 1

            qos = DATA_QOS
        else:

            def callback(data: bytes) -> None:
                write(conn, self.clock_ns, data)
                counts[topic] += 1

            qos = DATA_QOS
        if topic == REPORT_TOPIC:
            self.create_subscription(message_class(msgtype), topic, callback, qos, raw=True)
            return
        sub = self.create_subscription(message_class(msgtype), topic, callback, qos, raw=True)
        self._data.append((sub, callback))

    def _subscribe_bundles(
        self,
        topic: str,
        derived: list[str],
        record_self: bool,
        table: dict[str, str],
        batched: bool,
    ) -> None:
        """Record a named-values bundle topic (/motor/state, /<node>/signals): the ``derived``
        contract topics of each message, and the bundle itself if ``record_self``; taken from
        ``<topic>/batch`` in rows when ``batched`` (motor_sim.ros.batches), else per step."""
        writer = self._writer
        write = writer.write
        conns = [(t, writer.add_connection(t, table[t], typestore=TYPESTORE)) for t in derived]
        self_conn = None
        if record_self:
            self_conn = writer.add_connection(topic, table[topic], typestore=TYPESTORE)
        counts = self.counts
        pack = ContractBytes().pack
        packers: dict[tuple[tuple[str, ...], str], wire.Packer] = {}

        def write_derived(frame: str, ns: int, values: dict[str, float]) -> int:
            stamp = max(ns, 0)  # rosbag2 log times are unsigned
            for name, conn in conns:
                if name == CLOCK:
                    self.clock_ns = stamp
                write(conn, stamp, pack(name, frame, ns, values))
                counts[name] += 1
            return stamp

        if batched:

            def callback(data: bytes) -> None:
                frame, names, stamps, rows = read_rows(data)
                packer = packers.get((names, frame))
                if packer is None and self_conn is not None:
                    packer = packers[names, frame] = wire.named_values(names, frame)
                for ns, row in zip(stamps, rows, strict=True):
                    # the signals' rows derive nothing: no name -> value mapping for them
                    values = dict(zip(names, row, strict=True)) if conns else {}
                    stamp = write_derived(frame, ns, values)
                    if packer is not None:
                        write(self_conn, stamp, packer.pack(ns, *row))
                        counts[topic] += 1

            source = batch_topic(topic)
        else:
            read = wire.NamedValuesReader().read

            def callback(data: bytes) -> None:
                stamp = write_derived(*read(data))
                if self_conn is not None:
                    write(self_conn, stamp, data)
                    counts[topic] += 1

            source = topic
        sub = self.create_subscription(
            message_class(table[topic]), source, callback, DATA_QOS, raw=True
        )
        self._data.append((sub, callback))

    def drain(self) -> int:
        """Record every message already queued on the data topics; returns how many.

        The main loop calls this after each executor wake-up and then pauses for ``BATCH_PAUSE``,
        so a burst of messages costs one wake-up instead of one each (a wake-up rebuilds the
        wait set in Python, which at lockstep rates cost more than the writing)."""
        taken = 0
        for subscription, record in self._data:
            for data in queued(subscription):
                record(data)
                taken += 1
        return taken

    def _on_report(self, conn: Any, data: bytes) -> None:
        self._writer.write(conn, self.clock_ns, data)
        self.counts[REPORT_TOPIC] += 1
        msg = TYPESTORE.deserialize_cdr(data, REPORT_TYPE)
        try:
            name, counts = parse_report(msg)
        except ReportError as err:
            self.get_logger().warning(f"ignoring malformed publication report: {err}")
            return
        if unrecorded := sorted(set(counts) - set(self.counts)):
            self.get_logger().info(f"report of {name!r} lists unrecorded topics {unrecorded}")
        self.reports[name] = counts
        self.get_logger().info(f"publication report of {name!r}: {counts}")
        if self._deadline is None and self.wait_for <= self.reports.keys() and self.wait_for:
            self._deadline = time.monotonic() + self.finish_timeout
        self._check_finished()

    def missing(self) -> dict[str, int]:
        """Recorded topic -> messages reported but not (yet) received."""
        expected = summed_counts(self.reports)
        return {
            topic: expected[topic] - self.counts[topic]
            for topic in sorted(expected)
            if topic in self.counts and expected[topic] > self.counts[topic]
        }

    def _check_finished(self) -> None:
        if self._deadline is None or self.done.done():
            return
        self.drain()  # count what is queued before judging what is missing
        if not self.missing():
            self.done.set_result("complete")
        elif time.monotonic() >= self._deadline:
            self.done.set_result("timeout")

    def _flush(self) -> None:
        """Push what was recorded so far to the OS, so a SIGKILL loses at most FLUSH_PERIOD."""
        rosbags_compat.flush(self._writer)

    def close(self, reason: str) -> dict[str, Any]:
        """Close the bag (idempotent) and return the summary that main prints."""
        writer, self._writer = self._writer, None
        if writer is not None and writer.storage is not None:
            try:
                writer.close()
            except BaseException:
                writer.abort()
                raise
        missing = self.missing()
        missing_reports = sorted(self.wait_for - self.reports.keys())
        return {
            "event": run_events.RECORDER_FINISHED,
            "reason": reason,
            "complete": not missing and not missing_reports,
            "counts": dict(self.counts),
            "missing": missing,
            "missing_reports": missing_reports,
            "bag": str(self.output),
        }


class _StopRequest:
    """SIGINT and SIGTERM set :attr:`requested`, which the recorder's loop polls."""

    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.requested = True


def incomplete_line(summary: dict[str, Any], timeout: float) -> str:
    """What a bag closed on the finish timeout lacks, in one line (the run's failure reason)."""
    parts = [f"{topic}: {n} missing" for topic, n in summary["missing"].items()]
    if summary["missing_reports"]:
        parts.append(f"no report from {', '.join(summary['missing_reports'])}")
    return (
        f"bag incomplete {timeout:g} s after the last report ({'; '.join(parts)}), of "
        f"{sum(summary['counts'].values())} messages recorded"
    )


def _describe(text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text)


def main(args: list[str] | None = None) -> int:
    """Run the recorder; ends the process with its exit code (see the module docstring) once the
    bag is closed (a bad parameter returns 2)."""
    # Until the bag is closed, SIGINT and SIGTERM only ask the loop to stop (it looks every
    # 0.1 s), so the bag is closed while the context still lives. rclpy's own handlers shut
    # the context down at once, under the live node; a Fast DDS thread then crashed (SIGSEGV)
    # while the bag was being closed, once in about ten loaded suite runs.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = _StopRequest()
    teardown.show_crash_stacks()
    recorder: Recorder | None = None
    reason = "signal"
    summary: dict[str, Any] | None = None
    try:
        try:
            recorder = Recorder()
        except (*USER_ERRORS, ParameterException) as err:
            print(f"recorder: {err}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        # The EventsExecutor stops delivering raw keep-all samples here once about 5000 are
        # queued (seen at lockstep rates), so the recorder keeps the SingleThreadedExecutor.
        with spinning(recorder, "single") as executor:
            # spin_once in a loop rather than spin_until_future_complete, whose per-call
            # bookkeeping grew the recorder's memory with every message (the 1e6 soak).
            while not (stop.requested or recorder.done.done()):
                executor.spin_once(timeout_sec=0.1)
                if recorder.drain():
                    time.sleep(BATCH_PAUSE)
            recorder.drain()  # what arrived during the last pause goes into the bag too
        if recorder.done.done():
            reason = recorder.done.result()
    finally:
        if recorder is not None:
            summary = recorder.close(reason)
            # The bag is closed: say so before the node is torn down, and from now on end at a
            # signal and show a slow teardown's stacks, as every node does (motor_sim.ros.
            # teardown); the stop flag alone would leave SIGKILL as the only way out of a hang.
            print(json.dumps(summary), flush=True)
            teardown.final_process()
            teardown.begin()
            if reason == "timeout":
                recorder.get_logger().error(incomplete_line(summary, recorder.finish_timeout))
            participant_teardown.detach_listener(recorder)  # rmw's own wait can livelock
            recorder.destroy_node()
        rclpy.try_shutdown()
    # The bag is closed and the node torn down: end now, as every node does, without the
    # interpreter's finalization (seconds under load; motor_sim.ros.teardown).
    rclpy.get_default_context().destroy()
    teardown.end(EXIT_INCOMPLETE if reason == "timeout" else EXIT_OK)


if __name__ == "__main__":
    sys.exit(main())
