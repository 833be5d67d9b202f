"""Bag reading and CSV export on bags built here with rosbags' Writer (no ROS graph)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from motor_sim.ros.reports import REPORT_TOPIC, REPORT_TYPE
from servo_sim.analysis.export import COLUMNS, export_csv
from servo_sim.recording.bag_reader import BagError, read_bag

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
STEP_NS = 1_000_000  # 1 ms plant step
N = 50


def time_msg(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int):
    return T["std_msgs/msg/Header"](stamp=time_msg(ns), frame_id="")


def vector3_stamped(ns: int, x: float):
    vector = T["geometry_msgs/msg/Vector3"](x=x, y=0.0, z=0.0)
    return T["geometry_msgs/msg/Vector3Stamped"](header=header(ns), vector=vector)


def joint_state(ns: int, theta: float, omega: float):
    return T["sensor_msgs/msg/JointState"](
        header=header(ns),
        name=["other_joint", "output_shaft"],
        position=np.array([99.0, theta]),
        velocity=np.array([-99.0, omega]),
        effort=np.array([]),
    )


def wrench_stamped(ns: int, torque_z: float):
    v3 = T["geometry_msgs/msg/Vector3"]
    wrench = T["geometry_msgs/msg/Wrench"](force=v3(0.0, 0.0, 0.0), torque=v3(0.0, 0.0, torque_z))
    return T["geometry_msgs/msg/WrenchStamped"](header=header(ns), wrench=wrench)


def report(name: str, counts: dict[str, int]):
    kv = T["diagnostic_msgs/msg/KeyValue"]
    return T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name=name,
        message="final",
        hardware_id="",
        values=[kv(key=k, value=str(v)) for k, v in counts.items()],
    )


class Run:
    """Known values of a synthetic run; steps k = 0..N-1 at t_k = 2 s + k ms (+ 3 ns)."""

    def __init__(self, seed: int = 1) -> None:
        rng = np.random.default_rng(seed)
        self.t_ns = [2_000_000_003 + k * STEP_NS for k in range(N)]
        self.values = {
            name: rng.standard_normal(N) * 10.0
            for name in ("theta", "omega", "current", "tach_voltage", "voltage", "voltage_command")
        }
        # Load torque changes only at a few steps (and first appears at step 5): zero-order hold.
        self.torque_at = {5: 0.125, 17: -0.3333333333333333, 40: math.pi}


def write_bag(
    path: Path, run: Run, topics: set[str], storage: StoragePlugin = StoragePlugin.MCAP
) -> Path:
    """Write the topics of ``run`` (by name) into a closed bag at ``path``."""
    types = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/motor/current": "geometry_msgs/msg/Vector3Stamped",
        "/motor/tach_voltage": "geometry_msgs/msg/Vector3Stamped",
        "/motor/voltage": "geometry_msgs/msg/Vector3Stamped",
        "/motor/voltage_command": "geometry_msgs/msg/Vector3Stamped",
        "/motor/load_torque": "geometry_msgs/msg/WrenchStamped",
        "/clock": "rosgraph_msgs/msg/Clock",
        REPORT_TOPIC: REPORT_TYPE,
    }
    scalar = {
        "/motor/current": "current",
        "/motor/tach_voltage": "tach_voltage",
        "/motor/voltage": "voltage",
        "/motor/voltage_command": "voltage_command",
    }
    with Writer(path, version=Writer.VERSION_LATEST, storage_plugin=storage) as writer:
        conns = {
            topic: writer.add_connection(topic, types[topic], typestore=TYPESTORE)
            for topic in sorted(topics)
        }

        def put(topic: str, ns: int, msg) -> None:
            if topic in conns:
                data = TYPESTORE.serialize_cdr(msg, types[topic])
                writer.write(conns[topic], ns, data)

        for k, ns in enumerate(run.t_ns):
            put("/clock", ns, T["rosgraph_msgs/msg/Clock"](clock=time_msg(ns)))
            # The command answering step k arrives before the plant's next step.
            v = run.values
            put("/joint_states", ns, joint_state(ns, v["theta"][k], v["omega"][k]))
            for topic, name in scalar.items():
                put(topic, ns, vector3_stamped(ns, v[name][k]))
            if k in run.torque_at:
                put("/motor/load_torque", ns, wrench_stamped(ns, run.torque_at[k]))
        put(REPORT_TOPIC, run.t_ns[-1], report("plant", {"/joint_states": N}))
    return path


ALL_TOPICS = {
    "/joint_states",
    "/motor/current",
    "/motor/tach_voltage",
    "/motor/voltage",
    "/motor/voltage_command",
    "/motor/load_torque",
    "/clock",
    REPORT_TOPIC,
}


def read_csv(path: Path) -> tuple[list[str], list[list[float]]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(x) for x in row] for row in rows[1:]]


def expected_torque(run: Run, k: int) -> float:
    held = [value for step, value in run.torque_at.items() if step <= k]
    return held[-1] if held else math.nan


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_export_all_columns_exact(tmp_path, storage):
    run = Run()
    bag = write_bag(tmp_path / "bag", run, ALL_TOPICS, storage)
    result = export_csv(bag, tmp_path / "run.csv")
    header_row, rows = read_csv(tmp_path / "run.csv")
    assert header_row == [
        "t",
        "theta",
        "omega",
        "current",
        "tach_voltage",
        "voltage",
        "voltage_command",
        "load_torque",
    ]
    assert result.columns == tuple(header_row)
    assert result.rows == N
    assert not result.truncated
    assert len(rows) == N
    for k, row in enumerate(rows):
        values = dict(zip(header_row, row, strict=True))
        assert values["t"] == run.t_ns[k] / 1e9
        for name in ("theta", "omega", "current", "tach_voltage", "voltage_command"):
            assert values[name] == run.values[name][k], (name, k)  # exact: repr round-trip
        # The voltage reported at t_k+1 is the one applied over [t_k, t_k+1): row k holds it.
        if k + 1 < N:
            assert values["voltage"] == run.values["voltage"][k + 1]
        else:
            assert math.isnan(values["voltage"])
        torque = expected_torque(run, k)
        if math.isnan(torque):
            assert math.isnan(values["load_torque"])
        else:
            assert values["load_torque"] == torque


def test_missing_optional_topics_omit_columns(tmp_path):
    run = Run()
    bag = write_bag(tmp_path / "bag", run, {"/joint_states", "/motor/voltage", "/clock"})
    export_csv(bag, tmp_path / "run.csv")
    header_row, rows = read_csv(tmp_path / "run.csv")
    assert header_row == ["t", "theta", "omega", "voltage"]  # inertia model: no current
    assert [row[1] for row in rows] == run.values["theta"].tolist()


def test_exact_join_leaves_unanswered_steps_nan(tmp_path):
    """A voltage command stamped for a step that is not in /joint_states is not used."""
    run = Run()
    bag = tmp_path / "bag"
    with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as writer:
        js = writer.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=TYPESTORE
        )
        cmd = writer.add_connection(
            "/motor/voltage_command", "geometry_msgs/msg/Vector3Stamped", typestore=TYPESTORE
        )
        for k in range(3):
            ns = run.t_ns[k]
            msg = joint_state(ns, float(k), 0.0)
            writer.write(js, ns, TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
        for ns, value in ((run.t_ns[0], 1.0), (run.t_ns[2] + 1, 2.0), (run.t_ns[2], 3.0)):
            data = TYPESTORE.serialize_cdr(
                vector3_stamped(ns, value), "geometry_msgs/msg/Vector3Stamped"
            )
            writer.write(cmd, ns, data)
    export_csv(bag, tmp_path / "run.csv")
    header_row, rows = read_csv(tmp_path / "run.csv")
    assert header_row == ["t", "theta", "omega", "voltage_command"]
    commands = [row[3] for row in rows]
    assert commands[0] == 1.0
    assert math.isnan(commands[1])
    assert commands[2] == 3.0


def test_read_bag_arrays_and_reports(tmp_path):
    run = Run()
    data = read_bag(write_bag(tmp_path / "bag", run, ALL_TOPICS))
    assert not data.truncated
    js = data.joint_states
    assert js is not None
    assert js.stamp_ns.tolist() == run.t_ns
    assert np.array_equal(js["position"], run.values["theta"])
    assert np.isnan(js["effort"]).all()  # effort is empty in the messages
    assert np.array_equal(data["/motor/current"]["value"], run.values["current"])
    assert data["/motor/load_torque"]["torque_z"].tolist() == list(run.torque_at.values())
    assert data.clock is not None
    assert data.clock.stamp_ns.tolist() == run.t_ns
    assert (data.clock.log_time_ns == data.clock.stamp_ns).all()
    assert data.reports == {"plant": {"/joint_states": N}}
    assert data.topic_types[REPORT_TOPIC] == REPORT_TYPE
    # The storage file alone is a bag too.
    alone = read_bag(tmp_path / "bag" / "bag.mcap")
    assert alone.joint_states is not None
    assert alone.joint_states.stamp_ns.tolist() == run.t_ns


def test_csv_write_is_atomic(tmp_path):
    """A failing export leaves an existing CSV untouched and no temporary file behind."""
    target = tmp_path / "run.csv"
    target.write_text("old\n")
    with pytest.raises(BagError):
        export_csv(tmp_path / "nope", target, overwrite=True)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_not_a_bag_raises_bag_error_naming_the_file(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    with pytest.raises(BagError, match=r"notes\.txt.*not a rosbag2 bag"):
        read_bag(text)
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    with pytest.raises(BagError, match="empty_dir"):
        read_bag(empty)
    fake = tmp_path / "fake.mcap"
    fake.write_bytes(b"this is no mcap file at all")
    with pytest.raises(BagError, match=r"fake\.mcap"):
        read_bag(fake)
    with pytest.raises(BagError, match="does not exist"):
        read_bag(tmp_path / "missing")
    with pytest.raises(BagError, match="notes"):
        export_csv(text, tmp_path / "out.csv")
    assert not (tmp_path / "out.csv").exists()


def test_truncated_bag_without_complete_message_raises(tmp_path):
    bag = write_bag(tmp_path / "bag", Run(), ALL_TOPICS)  # one chunk: cut inside it
    mcap = bag / "bag.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match=r"bag\.mcap.*truncated"):
        read_bag(bag)
    with pytest.raises(BagError, match=r"bag\.mcap"):
        export_csv(bag, tmp_path / "out.csv")


def test_truncated_bag_keeps_complete_chunks(tmp_path):
    """Cut in the second of two chunks: the first chunk is recovered, truncated is set."""
    run = Run()
    bag = tmp_path / "bag"
    with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=TYPESTORE
        )
        for k, ns in enumerate(run.t_ns):
            msg = joint_state(ns, run.values["theta"][k], run.values["omega"][k])
            writer.write(conn, ns, TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            if k == 19:
                writer.storage.close_chunk()  # what the recorder's flush timer does
                first_chunk_end = writer.storage.bio.tell()
    mcap = bag / "bag.mcap"
    mcap.write_bytes(mcap.read_bytes()[: first_chunk_end + 100])
    data = read_bag(bag)
    assert data.truncated
    assert data.joint_states is not None
    assert data.joint_states.stamp_ns.tolist() == run.t_ns[:20]
    result = export_csv(bag, tmp_path / "run.csv")
    assert result.truncated
    assert result.rows == 20


def test_bag_without_expected_topics_raises(tmp_path):
    bag = tmp_path / "chatter"
    with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=TYPESTORE)
        data = TYPESTORE.serialize_cdr(T["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String")
        writer.write(conn, 1, data)
    with pytest.raises(BagError, match=r"chatter\.mcap.*none of the expected topics.*/chatter"):
        read_bag(bag)


def test_export_needs_joint_states(tmp_path):
    bag = write_bag(tmp_path / "bag", Run(), {"/motor/voltage", "/clock"})
    assert read_bag(bag).has_data("/motor/voltage")
    with pytest.raises(BagError, match="/joint_states"):
        export_csv(bag, tmp_path / "run.csv")
    assert not (tmp_path / "run.csv").exists()


def test_columns_table_documents_units():
    names = [c.name for c in COLUMNS]
    assert names[:3] == ["t", "theta", "omega"]
    assert all(c.unit for c in COLUMNS)
    doc = (Path(__file__).parents[1] / "docs" / "recording.md").read_text()
    for column in COLUMNS:
        assert f"`{column.name}`" in doc
