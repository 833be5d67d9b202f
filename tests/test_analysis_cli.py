"""Bad input to plot and metrics: one line naming the file and the problem, exit 2, nothing
written."""

from __future__ import annotations

from pathlib import Path

import pytest

from servo_sim.cli import main


def _bag_without_expected_topics(path: Path) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        msg = store.types["std_msgs/msg/String"](data="hi")
        writer.write(conn, 1, store.serialize_cdr(msg, conn.msgtype))
    return path


@pytest.mark.parametrize("kind", ["not_a_bag", "truncated", "no_topics", "missing"])
@pytest.mark.parametrize("command", ["plot", "metrics"])
def test_bad_bags_give_one_line_and_exit_2(tmp_path, capsys, kind: str, command: str) -> None:
    if kind == "not_a_bag":
        bag = tmp_path / "notes.txt"
        bag.write_text("hello")
    elif kind == "truncated":
        bag = tmp_path / "cut"
        bag.mkdir()
        (bag / "cut.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 40)
    elif kind == "no_topics":
        bag = _bag_without_expected_topics(tmp_path / "chatter")
    else:
        bag = tmp_path / "nowhere"
    out = tmp_path / "plots"
    args = [command, str(bag)] + (["--out", str(out)] if command == "plot" else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert str(bag) in err[0]
    assert "Traceback" not in err[0]
    assert not out.exists()
