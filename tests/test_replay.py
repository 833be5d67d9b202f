"""``servo-sim replay``: a bag written here, replayed over real DDS into the project's recorder."""

from __future__ import annotations

import json
import signal
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from servo_sim import cli_options
from servo_sim.recording.bag_reader import BagError, read_bag
from servo_sim.tools import replay as replay_mod

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
RECORDER = [sys.executable, "-m", "servo_sim.recording.recorder_node"]
TOPICS = ["/clock", "/joint_states", "/motor/voltage"]
N = 25
START_TIMEOUT = 20.0  # s: recorder process start and DDS matching


def stamp_ns(k: int) -> int:
    """Distinct simulation stamps 10 ms apart, with a non-trivial seconds part."""
    return 4_000_000_000 + k * 10_000_000 + 11


def _time(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_bag(path: Path, n: int = N, with_clock: bool = True) -> Path:
    """A closed MCAP bag: /joint_states, /motor/voltage (and /clock), log time = stamp."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer:
        conns = {
            "/joint_states": writer.add_connection(
                "/joint_states", "sensor_msgs/msg/JointState", typestore=TYPESTORE
            ),
            "/motor/voltage": writer.add_connection(
                "/motor/voltage", "geometry_msgs/msg/Vector3Stamped", typestore=TYPESTORE
            ),
        }
        if with_clock:
            conns["/clock"] = writer.add_connection(
                "/clock", "rosgraph_msgs/msg/Clock", typestore=TYPESTORE
            )
        for k in range(n):
            ns = stamp_ns(k)
            header = T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=f"f{k}")
            msgs = {
                "/joint_states": T["sensor_msgs/msg/JointState"](
                    header=header,
                    name=["output_shaft"],
                    position=np.array([0.1 * k]),
                    velocity=np.array([-0.5 * k]),
                    effort=np.array([1e-3 * k]),
                ),
                "/motor/voltage": T["geometry_msgs/msg/Vector3Stamped"](
                    header=header,
                    vector=T["geometry_msgs/msg/Vector3"](x=12.0 - k / 3, y=0.0, z=0.0),
                ),
            }
            if with_clock:
                msgs["/clock"] = T["rosgraph_msgs/msg/Clock"](clock=_time(ns))
            for topic, msg in msgs.items():
                data = TYPESTORE.serialize_cdr(msg, conns[topic].msgtype)
                writer.write(conns[topic], ns, data)
    return path


def bag_messages(path: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        return sorted((c.topic, t, bytes(d)) for c, t, d in reader.messages())


def invoke(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``servo-sim replay ARGV`` through a parser built with ``add_subparser`` (the CLI's
    parser class: a bad option is one line and exit 2)."""
    parser = cli_options.ArgumentParser(prog="servo-sim")
    replay_mod.add_subparser(parser.add_subparsers(dest="command", required=True))
    try:
        args = parser.parse_args(["replay", *argv])
        code = args.func(args)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def record(start_process, wait_until, output: Path, argv: list[str], capsys, expected: dict):
    """Start the recorder, replay into it, stop it once it has ``expected`` counts per topic."""
    recorder = start_process(
        [*RECORDER, "--ros-args", "-p", f"output:={output}", "-p", f"topics:=[{','.join(TOPICS)}]"]
    )
    code, out, err = invoke(
        capsys, *argv, "--rate", "0", "--wait-subscribers", "1", "--wait-timeout", "20"
    )
    assert code == 0, err
    assert out.startswith("replayed ") and out.count("\n") == 1

    def recorded() -> bool:
        try:  # the recorder flushes its MCAP chunk every 0.5 s; read_bag reads the open bag
            run = read_bag(output)
        except BagError:
            return False
        return all(len(run[t]) >= n for t, n in expected.items())

    wait_until(recorded, 10.0, "the recorder to write every replayed message")
    recorder.send_signal(signal.SIGINT)
    stdout, stderr = recorder.communicate(timeout=10)
    assert recorder.returncode == 0, stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["event"] == "recorder_finished"
    return out, summary


def test_replay_into_recorder_reproduces_the_bag(tmp_path, start_process, wait_until, capsys):
    bag = make_bag(tmp_path / "in")
    out, summary = record(
        start_process,
        wait_until,
        tmp_path / "rec",
        [str(bag)],
        capsys,
        dict.fromkeys(TOPICS, N),
    )
    assert f"/clock {N}, /joint_states {N}, /motor/voltage {N}" in out
    assert summary["counts"] == {**dict.fromkeys(TOPICS, N), "/servo_sim/publication_report": 0}
    original, again = bag_messages(bag), bag_messages(tmp_path / "rec")
    assert len(again) == len(original) == 3 * N
    for (topic, t, data), (topic2, t2, data2) in zip(original, again, strict=True):
        assert (topic2, t2) == (topic, t)
        msgtype = read_bag(bag).topic_types[topic]
        a = TYPESTORE.deserialize_cdr(data, msgtype)
        b = TYPESTORE.deserialize_cdr(data2, msgtype)
        assert repr(a) == repr(b)  # dataclasses with numpy arrays: compare their full repr
        assert data2 == data  # published as raw CDR: byte for byte the same


def test_replay_synthesises_clock_from_log_times(tmp_path, start_process, wait_until, capsys):
    bag = make_bag(tmp_path / "in", with_clock=False)
    out, _ = record(
        start_process,
        wait_until,
        tmp_path / "rec",
        [str(bag), "--topics", "/joint_states"],
        capsys,
        {"/clock": N, "/joint_states": N},
    )
    assert f"/clock (synthesised) {N}, /joint_states {N}" in out
    run = read_bag(tmp_path / "rec")
    assert run.clock.stamp_ns.tolist() == [stamp_ns(k) for k in range(N)]
    assert run["/joint_states"].log_time_ns.tolist() == [stamp_ns(k) for k in range(N)]
    assert len(run["/motor/voltage"]) == 0


@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_rate_scales_the_wall_time(tmp_path, capsys, rate):
    bag = make_bag(tmp_path / "in")
    code, out, err = invoke(capsys, str(bag), "--rate", str(rate), "--topics", "/motor/voltage")
    assert code == 0, err
    wall = float(out.split(" in ")[1].split(" s")[0])
    expected = (stamp_ns(N - 1) - stamp_ns(0)) * 1e-9 / rate  # 0.24 s of simulation time
    assert expected * 0.95 <= wall <= expected + 1.0


def test_loop_runs_until_ctrl_c(tmp_path, capsys, monkeypatch):
    bag = make_bag(tmp_path / "in")
    play_once = replay_mod._play_once
    calls = []

    def interrupt_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        play_once(*args)

    monkeypatch.setattr(replay_mod, "_play_once", interrupt_third)
    code, out, err = invoke(capsys, str(bag), "--rate", "0", "--loop", "--no-clock")
    assert code == 0, err
    assert out == (
        f"replayed {bag}: {4 * N} messages (/joint_states {2 * N}, /motor/voltage {2 * N}) "
        + out.split(") ", 1)[1]
    )
    assert out.rstrip().endswith("2 loops (interrupted)")


def _cut_after_first_chunk(src: Path, dst: Path) -> None:
    """Keep the MCAP magic, header and first chunk: a bag whose writer never closed."""
    data = src.read_bytes()
    pos = 8
    while True:
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + length
        if opcode == 0x06:
            break
    dst.write_bytes(data[:pos])


@pytest.fixture
def no_publishing(monkeypatch):
    """Fail the test if anything reaches the ROS side of the replay."""

    def refuse(*args, **kwargs):
        raise AssertionError("replay() was called for a bad input")

    monkeypatch.setattr(replay_mod, "replay", refuse)


def test_bad_inputs_are_one_line_user_errors(tmp_path, capsys, no_publishing):
    bag = make_bag(tmp_path / "in")
    (tmp_path / "notes.txt").write_text("not a bag\n")
    (tmp_path / "empty").mkdir()
    (tmp_path / "cut").mkdir()
    mcap = next(bag.glob("*.mcap"))
    (tmp_path / "cut" / "cut.mcap").write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 3])
    (tmp_path / "killed").mkdir()
    _cut_after_first_chunk(mcap, tmp_path / "killed" / "killed.mcap")
    other = Writer(tmp_path / "other", version=9, storage_plugin=StoragePlugin.MCAP)
    with other:
        conn = other.add_connection("/chatter", "std_msgs/msg/String", typestore=TYPESTORE)
        other.write(
            conn, 1, TYPESTORE.serialize_cdr(T["std_msgs/msg/String"](data="hi"), conn.msgtype)
        )

    cases = [
        ([str(tmp_path / "missing")], f"{tmp_path / 'missing'}: does not exist"),
        ([str(tmp_path / "notes.txt")], f"{tmp_path / 'notes.txt'}: not a rosbag2 bag"),
        ([str(tmp_path / "empty")], f"{tmp_path / 'empty'}: not a rosbag2 bag"),
        ([str(tmp_path / "cut")], f"{tmp_path / 'cut' / 'cut.mcap'}: truncated or corrupt"),
        ([str(tmp_path / "killed")], f"{tmp_path / 'killed' / 'killed.mcap'}: truncated bag"),
        ([str(tmp_path / "other")], "none of the expected topics"),
        (
            [str(bag), "--topics", "/joint_states", "/x"],
            f"topic '/x' is not in bag {bag} (topics: /clock, /joint_states, /motor/voltage)",
        ),
        ([str(bag), "--rate", "-1"], "argument --rate: expected a number >= 0, got '-1'"),
        ([str(bag), "--wait-timeout", "0"], "argument --wait-timeout: expected a number > 0"),
    ]
    for argv, message in cases:
        code, out, err = invoke(capsys, *argv)
        assert (code, out) == (2, ""), argv
        assert err.startswith("servo-sim replay: ") and err.count("\n") == 1, err
        assert message in err, err


def test_no_subscribers_within_timeout_is_a_user_error(tmp_path, capsys):
    bag = make_bag(tmp_path / "in")
    code, out, err = invoke(
        capsys, str(bag), "--wait-subscribers", "1", "--wait-timeout", "0.3", "--no-clock"
    )
    assert (code, out) == (2, "")
    assert "matched subscribers, not 1, after 0.3 s" in err and err.count("\n") == 1
