"""The private rclpy and rosbags internals behind the two compat adapters: pinned versions, and
the internals still there and behaving as used. An upgrade fails here first, loudly."""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

import pytest

from motor_sim.ros import rclpy_compat
from servo_sim.recording import rosbags_compat

REQUIREMENTS = Path(__file__).resolve().parents[1] / "requirements.txt"


def _pinned(requirement: str) -> str:
    text = REQUIREMENTS.read_text()
    match = re.search(rf"^{re.escape(requirement)}(\[[^\]]*\])?==(\S+)$", text, re.M)
    assert match, f"{requirement} is not pinned in {REQUIREMENTS}"
    return match.group(2)


@pytest.mark.parametrize(
    ("distribution", "adapter"),
    [("ros-jazzy-rclpy", rclpy_compat), ("rosbags", rosbags_compat)],
)
def test_the_adapter_was_checked_against_the_installed_and_pinned_release(distribution, adapter):
    assert metadata.version(distribution) == adapter.PINNED_VERSION, (
        f"{distribution} {metadata.version(distribution)} is installed but {adapter.__name__} "
        f"was checked against {adapter.PINNED_VERSION}: re-check its private internals"
    )
    assert _pinned(distribution) == adapter.PINNED_VERSION


def test_rcl_error_is_what_a_refused_publish_raises():
    assert issubclass(rclpy_compat.RCLError, RuntimeError)


def test_queued_takes_every_message_waiting_on_a_subscription(rclpy_context, wait_until):
    from rclpy.node import Node
    from std_msgs.msg import Int32

    from motor_sim.ros import qos

    node = Node("compat_probe", context=rclpy_context)
    try:
        sub = node.create_subscription(Int32, "/compat_probe", lambda _: None, qos.LOCKSTEP)
        pub = node.create_publisher(Int32, "/compat_probe", qos.LOCKSTEP)
        wait_until(lambda: pub.get_subscription_count() == 1, 10.0, "the probe to match")
        for i in range(5):
            pub.publish(Int32(data=i))
        taken: list[int] = []

        def took_all() -> bool:
            taken.extend(m.data for m in rclpy_compat.queued(sub))
            return len(taken) >= 5

        wait_until(took_all, 10.0, "five queued messages")
        assert taken == [0, 1, 2, 3, 4]
    finally:
        node.destroy_node()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_flush_puts_the_recorded_messages_in_the_file(tmp_path, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    bag = tmp_path / "bag"
    writer = Writer(bag, version=9, storage_plugin=plugin)
    writer.open()
    try:
        conn = writer.add_connection("/n", "std_msgs/msg/Int32", typestore=store)
        data = store.serialize_cdr(store.types["std_msgs/msg/Int32"](data=7), conn.msgtype)
        writer.write(conn, 1, data)
        (file,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
        before = file.stat().st_size
        rosbags_compat.flush(writer)
        if storage == "mcap":
            assert not writer.storage.chunk.msgs
            assert file.stat().st_size > before
        else:
            import sqlite3

            with sqlite3.connect(file) as other:
                assert other.execute("SELECT COUNT(*) FROM messages").fetchone() == (1,)
    finally:
        writer.close()
