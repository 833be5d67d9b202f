"""Recorder: real DDS, the recorder in a subprocess, messages published from this process."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from motor_sim.ros.reports import REPORT_QOS, REPORT_TOPIC, make_report, parse_report
from servo_sim.recording.bag_reader import read_bag
from servo_sim.recording.recorder_node import has_leading_stamp, leading_stamp_ns, message_class

RECORDER = str(Path(sys.executable).parent / "recorder")
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
PUB_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=5000,
)
START_TIMEOUT = 20.0  # s: recorder process start and DDS matching


def stamp(k: int) -> Time:
    """Distinct simulation stamps 1 ms apart, with a non-trivial seconds part."""
    ns = 3_000_000_000 + k * 1_000_000 + 7
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_messages(k: int) -> dict[str, object]:
    clock = Clock(clock=stamp(k))
    joint = JointState(name=["output_shaft"], position=[0.1 * k], velocity=[-0.5 * k], effort=[])
    joint.header.stamp = stamp(k)
    voltage = Vector3Stamped()
    voltage.header.stamp = stamp(k)
    voltage.vector.x = 12.0 - k / 3.0
    torque = WrenchStamped()
    torque.header.stamp = stamp(k)
    torque.wrench.torque.z = k * 1e-3
    return {
        "/clock": clock,
        "/joint_states": joint,
        "/motor/voltage": voltage,
        "/motor/load_torque": torque,
    }


TOPICS = ["/clock", "/joint_states", "/motor/voltage", "/motor/load_torque"]


def start_recorder(start_process, output: Path, *params: str) -> subprocess.Popen[str]:
    args = [RECORDER, "--ros-args", "-p", f"output:={output}"]
    args += ["-p", f"topics:=[{','.join(TOPICS)}]"]
    for param in params:
        args += ["-p", param]
    return start_process(args)


class Publisher:
    """The test's publishing node ``pub`` with one publisher per topic and the report."""

    def __init__(self, context, name: str = "pub") -> None:
        self.node = Node(name, context=context)
        self.pubs = {
            topic: self.node.create_publisher(type(msg), topic, PUB_QOS)
            for topic, msg in make_messages(0).items()
        }
        self.report = self.node.create_publisher(DiagnosticStatus, REPORT_TOPIC, REPORT_QOS)
        self.sent: dict[str, list[object]] = {topic: [] for topic in self.pubs}

    def matched(self) -> bool:
        publishers = [*self.pubs.values(), self.report]
        return all(p.get_subscription_count() >= 1 for p in publishers)

    def publish_step(self, k: int) -> None:
        for topic, msg in make_messages(k).items():
            self.pubs[topic].publish(msg)
            self.sent[topic].append(msg)

    def publish_report(self, counts: dict[str, int] | None = None) -> None:
        counts = counts or {topic: len(msgs) for topic, msgs in self.sent.items()}
        self.report.publish(make_report(self.node.get_name(), counts))


def finished(proc: subprocess.Popen[str], timeout: float) -> tuple[int, dict, str]:
    out, err = proc.communicate(timeout=timeout)
    lines = [line for line in out.splitlines() if line.startswith("{")]
    assert len(lines) == 1, f"expected one JSON line, got stdout {out!r} stderr {err!r}"
    return proc.returncode, json.loads(lines[0]), err


def header_stamp_ns(msg) -> int:
    time = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return time.sec * 1_000_000_000 + time.nanosec


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_records_everything_and_exits_by_itself(
    tmp_path, storage, rclpy_context, start_process, wait_until
):
    bag = tmp_path / "bag"
    proc = start_recorder(start_process, bag, "wait_for:=[pub]", f"storage:={storage}")
    pub = Publisher(rclpy_context)
    wait_until(lambda: pub.matched() or proc.poll() is not None, START_TIMEOUT, "matching")
    assert proc.poll() is None, proc.communicate()
    n = 200
    for k in range(n):
        pub.publish_step(k)
    pub.publish_report()

    rc, summary, err = finished(proc, timeout=20)
    assert rc == 0, err
    assert summary["event"] == "recorder_finished"
    assert summary["complete"] is True
    assert summary["reason"] == "complete"
    assert summary["missing"] == {}
    assert summary["counts"] == {**dict.fromkeys(TOPICS, n), REPORT_TOPIC: 1}

    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        got: dict[str, list[tuple[int, bytes]]] = {}
        for conn, log_time, data in reader.messages():
            got.setdefault(conn.topic, []).append((log_time, bytes(data)))
        types = {c.topic: c.msgtype for c in reader.connections}
    assert types[REPORT_TOPIC] == "diagnostic_msgs/msg/DiagnosticStatus"
    for topic in TOPICS:
        sent = pub.sent[topic]
        # Stamps are distinct and increase with k; the stored CDR decodes to what was sent.
        # (No byte comparison with serialize_message: it leaves CDR padding uninitialized.)
        by_stamp = sorted(got[topic])
        assert len(by_stamp) == n
        for (log_time, data), msg in zip(by_stamp, sent, strict=True):
            assert deserialize_message(data, type(msg)) == msg, topic
            assert log_time == header_stamp_ns(msg), topic
    ((_, report_data),) = got[REPORT_TOPIC]
    name, counts = parse_report(
        TYPESTORE.deserialize_cdr(report_data, "diagnostic_msgs/msg/DiagnosticStatus")
    )
    assert (name, counts) == ("pub", dict.fromkeys(TOPICS, n))
    pub.node.destroy_node()


def publish_until_flushed(pub: Publisher, bag: Path, proc, wait_until) -> int:
    """Publish steps until a first chunk reached the disk; returns the number of steps sent."""
    state = {"k": 0}

    def flushed() -> bool:
        for _ in range(20):
            pub.publish_step(state["k"])
            state["k"] += 1
        if proc.poll() is not None:
            return True
        try:
            return len(read_bag(bag)["/joint_states"]) > 0
        except ValueError:
            return False

    wait_until(flushed, 15.0, "a flushed chunk in the live bag", poll=0.01)
    assert proc.poll() is None, proc.communicate()
    return state["k"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_stream_leaves_complete_bag(
    tmp_path, sig, rclpy_context, start_process, wait_until
):
    bag = tmp_path / "bag"
    proc = start_recorder(start_process, bag, "wait_for:=[nobody]")
    pub = Publisher(rclpy_context)
    wait_until(lambda: pub.matched() or proc.poll() is not None, START_TIMEOUT, "matching")
    k = publish_until_flushed(pub, bag, proc, wait_until)
    proc.send_signal(sig)
    for j in range(k, k + 100):  # still streaming while the recorder shuts down
        pub.publish_step(j)
    rc, summary, err = finished(proc, timeout=15)
    assert rc == 0, err
    assert summary["reason"] == "signal"
    assert summary["complete"] is False
    assert summary["missing_reports"] == ["nobody"]

    assert (bag / "metadata.yaml").exists()
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps = [t for c, t, _ in reader.messages() if c.topic == "/joint_states"]
    assert counts == summary["counts"]
    assert len(stamps) >= 1
    sent = [header_stamp_ns(m) for m in pub.sent["/joint_states"]]
    assert stamps == sent[: len(stamps)]  # a gap-free prefix of what was published
    run = read_bag(bag)
    assert not run.truncated
    pub.node.destroy_node()


def test_sigkill_loses_at_most_the_open_chunk(tmp_path, rclpy_context, start_process, wait_until):
    bag = tmp_path / "bag"
    proc = start_recorder(start_process, bag, "wait_for:=[nobody]")
    pub = Publisher(rclpy_context)
    wait_until(lambda: pub.matched() or proc.poll() is not None, START_TIMEOUT, "matching")
    publish_until_flushed(pub, bag, proc, wait_until)
    proc.kill()
    proc.wait(timeout=10)

    assert not (bag / "metadata.yaml").exists()
    run = read_bag(bag)
    assert run.truncated
    joint = run["/joint_states"]
    sent = [header_stamp_ns(m) for m in pub.sent["/joint_states"]]
    assert len(joint) >= 1
    assert joint.stamp_ns.tolist() == sent[: len(joint)]
    assert (joint.log_time_ns == joint.stamp_ns).all()
    pub.node.destroy_node()


def test_finish_timeout_reports_missing_and_exits_3(
    tmp_path, rclpy_context, start_process, wait_until
):
    bag = tmp_path / "bag"
    proc = start_recorder(start_process, bag, "wait_for:=[pub]", "finish_timeout:=0.5")
    pub = Publisher(rclpy_context)
    wait_until(lambda: pub.matched() or proc.poll() is not None, START_TIMEOUT, "matching")
    for k in range(5):
        pub.publish_step(k)
    pub.publish_report({"/joint_states": 8, "/clock": 5})
    rc, summary, err = finished(proc, timeout=15)
    assert rc == 3, err
    assert summary["complete"] is False
    assert summary["reason"] == "timeout"
    assert summary["missing"] == {"/joint_states": 3}
    assert summary["counts"]["/joint_states"] == 5
    # The run's failure reason (the log's last line) names what is missing.
    last = [line for line in err.splitlines() if line.strip()][-1]
    assert last.endswith(
        "bag incomplete 0.5 s after the last report (/joint_states: 3 missing), "
        f"of {sum(summary['counts'].values())} messages recorded"
    ), err
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:  # closed cleanly
        assert sum(c.msgcount for c in reader.connections) == 4 * 5 + 1
    pub.node.destroy_node()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (["topics:=[/clock,/not_known]"], "unknown topics"),
        (["storage:=rosbag1"], "storage must be"),
        (["finish_timeout:=-1.0"], "finish_timeout"),
        (["extra_topics:=[/a]", "topic_types:=[no_pkg/msg/Nope]"], "not in the Jazzy typestore"),
        (["state_topic:=/reference"], "state_topic '/reference' must carry sensor_msgs/msg/Joint"),
    ],
)
def test_bad_parameters_exit_2_without_writing(tmp_path, start_process, params, message):
    bag = tmp_path / "bag"
    args = [RECORDER, "--ros-args", "-p", f"output:={bag}"]
    for param in params:
        args += ["-p", param]
    proc = start_process(args)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 2
    assert message in err
    assert not bag.exists()


def test_refuses_existing_output(tmp_path, start_process):
    bag = tmp_path / "bag"
    bag.mkdir()
    proc = start_process([RECORDER, "--ros-args", "-p", f"output:={bag}"])
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 2
    assert "exists already" in err
    assert list(bag.iterdir()) == []


def _stamped_messages() -> list[tuple[str, object]]:
    """One rosbags message per stamped type, stamp 1234567.987654321 s, odd-length strings."""
    types = TYPESTORE.types
    t = types["builtin_interfaces/msg/Time"](sec=1_234_567, nanosec=987_654_321)
    header = types["std_msgs/msg/Header"](stamp=t, frame_id="odd_frame")
    vector3 = types["geometry_msgs/msg/Vector3"]
    status = types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name="n",
        message="final",
        hardware_id="",
        values=[types["diagnostic_msgs/msg/KeyValue"](key="/a", value="3")],
    )
    return [
        ("rosgraph_msgs/msg/Clock", types["rosgraph_msgs/msg/Clock"](clock=t)),
        (
            "sensor_msgs/msg/JointState",
            types["sensor_msgs/msg/JointState"](
                header=header,
                name=["output_shaft", "x"],
                position=np.array([1.0, 2.0]),
                velocity=np.array([]),
                effort=np.array([]),
            ),
        ),
        (
            "geometry_msgs/msg/Vector3Stamped",
            types["geometry_msgs/msg/Vector3Stamped"](header=header, vector=vector3(1.5, 0, 0)),
        ),
        (
            "geometry_msgs/msg/WrenchStamped",
            types["geometry_msgs/msg/WrenchStamped"](
                header=header,
                wrench=types["geometry_msgs/msg/Wrench"](
                    force=vector3(0, 0, 0), torque=vector3(0, 0, 0.25)
                ),
            ),
        ),
        (
            "trajectory_msgs/msg/JointTrajectory",
            types["trajectory_msgs/msg/JointTrajectory"](
                header=header, joint_names=["output_shaft"], points=[]
            ),
        ),
        (
            "diagnostic_msgs/msg/DiagnosticArray",
            types["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[status]),
        ),
    ]


EXPECTED_NS = 1_234_567 * 1_000_000_000 + 987_654_321


@pytest.mark.parametrize(("msgtype", "msg"), _stamped_messages(), ids=lambda x: str(x)[:36])
@pytest.mark.parametrize("little_endian", [True, False], ids=["le", "be"])
def test_stamp_at_byte_offset_matches_deserialize_cdr(msgtype, msg, little_endian):
    assert has_leading_stamp(msgtype)
    data = TYPESTORE.serialize_cdr(msg, msgtype, little_endian=little_endian)
    assert data[:2] == (b"\x00\x01" if little_endian else b"\x00\x00")
    expected = header_stamp_ns(TYPESTORE.deserialize_cdr(data, msgtype))
    assert expected == EXPECTED_NS
    assert leading_stamp_ns(data, msgtype) == expected  # be: the deserializing path


@pytest.mark.parametrize(
    "rclpy_msg",
    [
        Clock(clock=Time(sec=1_234_567, nanosec=987_654_321)),
        JointState(),
        Vector3Stamped(),
        WrenchStamped(),
        JointTrajectory(),
        DiagnosticArray(),
    ],
    ids=lambda m: type(m).__name__,
)
def test_stamp_offset_on_rclpy_serialized_bytes(rclpy_msg):
    """The bytes rclpy produces (what a raw subscription receives) have the stamp at 4..12."""
    if not isinstance(rclpy_msg, Clock):
        rclpy_msg.header.stamp = Time(sec=1_234_567, nanosec=987_654_321)
        rclpy_msg.header.frame_id = "odd_frame"
    msgtype = f"{type(rclpy_msg).__module__.split('.')[0]}/msg/{type(rclpy_msg).__name__}"
    assert message_class(msgtype) is type(rclpy_msg)
    data = serialize_message(rclpy_msg)
    assert data[:2] == b"\x00\x01"
    assert leading_stamp_ns(data, msgtype) == EXPECTED_NS


@pytest.mark.parametrize(
    "msgtype", ["diagnostic_msgs/msg/DiagnosticStatus", "std_msgs/msg/Float64"]
)
def test_types_without_leading_stamp_use_the_clock(msgtype):
    assert not has_leading_stamp(msgtype)


def test_report_round_trip_and_validation():
    msg = make_report("plant", {"/joint_states": 10, "/clock": 0})
    assert msg.message == "final"
    assert parse_report(msg) == ("plant", {"/joint_states": 10, "/clock": 0})
    assert REPORT_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert REPORT_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert REPORT_QOS.depth == 100
    with pytest.raises(ValueError, match="int >= 0"):
        make_report("plant", {"/clock": -1})
    bad = make_report("plant", {"/clock": 1})
    bad.values[0].value = "many"
    with pytest.raises(ValueError, match="no int"):
        parse_report(bad)
    bad.message = "progress"
    with pytest.raises(ValueError, match="not 'final'"):
        parse_report(bad)


def test_private_context_is_isolated(rclpy_context, ros_domain_id):
    assert 215 <= ros_domain_id <= 231  # conftest's DOMAIN_IDS
    assert rclpy.ok(context=rclpy_context)
    assert rclpy_context.get_domain_id() == ros_domain_id
