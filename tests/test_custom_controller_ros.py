"""examples/custom_controller through ``servo-sim run`` (real ROS processes, a domain of its own)
and ``--in-process``: the user's law hosted by the controller node and stepped in this process
leaves the same bag, message for message and byte for byte (but /diagnostics, which only the
ROS run's watchdog publishes, and the publication reports, which count each run's transport).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from servo_sim import cli
from servo_sim.analysis.export import build_table
from servo_sim.recording.bag_reader import read_bag

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_controller"
#: Topics only a ROS run has, or whose messages describe the run's transport.
NOT_COMPARED = ("/diagnostics", "/servo_sim/publication_report")


def _example_copy(directory: Path) -> Path:
    """The example with absolute paths and a watchdog that a loaded test machine cannot trip
    (a starved step would put the ROS run's drive in its safe state, see test_ros_runs)."""
    data = yaml.safe_load((EXAMPLE / "experiment.yaml").read_text())
    data["parameters"] = str((EXAMPLE / data["parameters"]).resolve())
    data["controllers"][0]["path"] = str(EXAMPLE)
    data["plant"] = {"command_timeout": 30.0}
    path = directory / "experiment.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Topic -> (log time, CDR bytes) of every message, in the bag's order."""
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with AnyReader([bag]) as reader:
        for connection, log_time, raw in reader.messages():
            out[connection.topic].append((log_time, bytes(raw)))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    directory = tmp_path_factory.mktemp("custom_controller")
    experiment = _example_copy(directory)
    out = {"ros": directory / "ros", "local": directory / "local"}
    common = ["run", str(experiment), "--no-progress", "--out"]
    assert cli.main([*common, str(out["ros"]), "--timeout", "120"]) == 0  # reserves a domain
    assert cli.main([*common, str(out["local"]), "--in-process"]) == 0
    return out


def test_the_law_ran_as_the_custom_controller_node(runs) -> None:
    summary = json.loads((runs["ros"] / "run.json").read_text())
    assert summary["mode"] == "ros" and summary["controller"]["node"] == "custom_controller"
    assert summary["controller"]["gains"]["law"] == "state_feedback:StateFeedback"
    params = yaml.safe_load((runs["ros"] / "params" / "custom_controller.yaml").read_text())
    assert params["custom_controller"]["ros__parameters"]["law_path"] == str(EXAMPLE)
    events = [e["label"] for e in summary["events"]]
    assert events == ["load step 0.5 N m", "k_i = 800.0"]


def test_ros_and_in_process_bags_hold_the_same_messages_byte_for_byte(runs) -> None:
    ros = _messages(runs["ros"] / "bag")
    local = _messages(runs["local"] / "bag")
    assert set(ros) - set(local) == {"/diagnostics"} and set(local) <= set(ros)
    compared = sorted(set(local) - set(NOT_COMPARED))
    assert {"/custom_controller/signals", "/motor/voltage_command", "/servo_sim/events"} <= set(
        compared
    )
    for topic in compared:
        assert len(ros[topic]) == len(local[topic]) > 0, topic
        assert ros[topic] == local[topic], topic


def test_ros_and_in_process_tables_are_equal_exactly(runs) -> None:
    ros = build_table(read_bag(runs["ros"] / "bag"))
    local = build_table(read_bag(runs["local"] / "bag"))
    assert list(ros) == list(local) and len(ros["t"]) == 501
    for column, values in local.items():
        if values.dtype == object:  # the `controller` column: node names
            assert ros[column].tolist() == values.tolist(), column
        else:
            assert np.array_equal(ros[column], values, equal_nan=True), column
    # The law closed the loop: the load pushed the shaft back by about 1 %, and the integral
    # took the offset out (a proportional law alone would keep R T_L/(n k k_theta) = 0.021 rad).
    theta, t = local["theta"], local["t"]
    assert theta[t > 0.25].min() < 0.995
    assert abs(theta[-1] - 1.0) < 2e-3
