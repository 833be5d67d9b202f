"""The Foxglove bridge, seen by a protocol client: what a viewer receives equals the bag, and a
gain set through it is applied or refused exactly as ``servo-sim param set`` does."""

from __future__ import annotations

import argparse
import contextlib
import io
import threading
import time
from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from servo_sim.experiment import load_experiments
from servo_sim.orchestration.ros_run import run_experiment
from servo_sim.paths import config_dir
from servo_sim.tools import param as param_tool
from servo_sim.tools.foxglove_bridge import (
    BridgeError,
    FoxgloveBridge,
    bridge_observer,
    message_definition,
)


def _bag_samples(bag: Path, topic: str) -> list[tuple[int, tuple]]:
    """(log time, sample) of ``topic`` read with the MCAP readers Foxglove itself uses."""
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (m.log_time, _joint(d)) for _, _, m, d in reader.iter_decoded_messages(topics=[topic])
        ]


def _joint(msg) -> tuple:
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return stamp, tuple(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)


def _param_line(action: str, domain_id: int, *rest: str) -> tuple[int, str]:
    """Exit code and output line of ``servo-sim param ACTION pid_controller ...``."""
    names = {"get": ["name"], "set": ["name", "value"]}[action]
    args = argparse.Namespace(
        param_action=action,
        node="pid_controller",
        timeout=20.0,  # a new DDS participant: discovery under load
        domain_id=domain_id,
        describe=False,
        **dict(zip(names, rest, strict=True)),
    )
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = param_tool.run(args)
    return code, (out.getvalue() + err.getvalue()).strip()


def _catch(func, into: dict) -> None:
    try:
        func()
    except BaseException as err:  # handed to the test's thread
        into["error"] = err


def test_message_definition_is_the_bags() -> None:
    """The schema the bridge advertises is the text the recorder's MCAP carries."""
    assert message_definition("sensor_msgs/msg/JointState").startswith(
        "std_msgs/Header header\nstring[] name\nfloat64[] position"
    )


def test_lockstep_run_through_the_bridge_equals_the_bag(tmp_path: Path) -> None:
    """Subscribe to /joint_states before step 0, receive every sample of a lockstep run and
    decode it from the advertised schema: equal to the bag's; set ki (applied) and a negative
    ki (refused with param set's own line) through the bridge while the run goes."""
    (exp,) = load_experiments(
        config_dir() / "experiments" / "pid_speed_ki_sweep.yaml",
        {"duration": 10.0, "sweep": None},  # the viewer's parameter calls land mid-run under load
    )
    observe = bridge_observer(exp, port=0)
    bridges: list[FoxgloveBridge] = []
    seen: dict = {}
    clients: list[FoxgloveClient] = []

    @contextlib.contextmanager
    def observer(domain_id: int):
        """The run's bridge, left only once the viewer holds all it forwarded: a viewer that
        lags on a loaded machine must not lose the tail when the server stops."""
        bridge = observe(domain_id)
        bridge.wait_for_subscription = {"/joint_states"}
        bridges.append(bridge)
        with bridge:
            yield bridge
            bridge._drain()
            seen["forwarded"] = bridge.counts["/joint_states"]
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not (
                clients and len(clients[0].messages.get("/joint_states", [])) >= seen["forwarded"]
            ):
                time.sleep(0.02)

    def viewer() -> None:
        """What a user at Foxglove does while the run goes (run_experiment needs the main
        thread for its Ctrl-C handler, so the viewer is the thread)."""
        deadline = time.monotonic() + 60.0
        while not (bridges and bridges[0]._server is not None):
            assert time.monotonic() < deadline, "the bridge did not start"
            time.sleep(0.02)
        bridge = bridges[0]
        with FoxgloveClient(bridge.url, timeout=30.0) as client:  # answers under load
            clients.append(client)
            client.subscribe("/joint_states")
            client.wait(lambda: len(client.messages.get("/joint_states", [])) > 10, "samples")
            seen["applied"] = client.set_parameters({"/pid_controller.ki": 250.0})
            seen["get"] = _param_line("get", bridge.domain_id, "ki")
            seen["refused"] = client.set_parameters({"/pid_controller.ki": -1.0})
            client.wait(lambda: client.statuses, "status message")
            seen["status"] = client.statuses[-1]["message"]
            seen["param_set"] = _param_line("set", bridge.domain_id, "ki", "-1.0")
            client.wait(lambda: "done" in seen, "end of the run", timeout=120.0)
            seen["received"] = [_joint(m) for _, m in client.decoded("/joint_states")]

    thread = threading.Thread(target=lambda: _catch(viewer, seen), daemon=True)
    thread.start()
    try:
        result = run_experiment(
            exp, tmp_path / "run", progress=False, observer=observer, wall_timeout=120.0
        )
    finally:
        seen["done"] = True
        thread.join(timeout=30.0)
    if "error" in seen:
        raise seen["error"]
    assert seen["applied"] == {"/pid_controller.ki": 250.0}
    assert seen["get"] == (0, "250.0")
    assert seen["refused"] == {"/pid_controller.ki": 250.0}, "the old value stays"
    code, line = seen["param_set"]
    assert code == param_tool.REJECTED
    assert seen["status"] == line
    assert "out of range" in line
    received = seen["received"]
    bag = _bag_samples(result.bag, "/joint_states")
    assert len(bag) == exp.steps + 1
    assert seen["forwarded"] == len(bag), "the bridge forwarded every published sample"
    assert received == [sample for _, sample in bag]


def test_a_used_port_is_one_clear_error() -> None:
    with FoxgloveBridge(port=0) as first:
        second = FoxgloveBridge(port=first.port)
        with pytest.raises(BridgeError, match=f"cannot listen on 127.0.0.1:{first.port}"):
            second.__enter__()
