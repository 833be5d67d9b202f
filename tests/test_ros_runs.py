"""`servo-sim run` through real ROS processes: the bag equals the in-process run, sample for
sample, holds every published message, and the run directory is laid out as documented.

Each ROS run reserves its own domain in 1..100 for the whole run, apart from this test
process's own domain (215..231, see conftest). Experiments are trimmed copies of the shipped
files (0.2-0.5 s of simulated time) so the module stays within a minute on a small machine.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from run_data import assert_same_run_data, bulk_topics, read_message_by_message

from motor_sim import topics
from motor_sim.ros import affinity
from motor_sim.ros.executors import executor_kind
from servo_sim import cli
from servo_sim.analysis.export import build_table
from servo_sim.analysis.loaded_run import SUMMARY_JSON
from servo_sim.orchestration.domains import DOMAIN_RANGE
from servo_sim.paths import config_dir
from servo_sim.recording.bag_reader import read_bag

EXPERIMENTS = config_dir() / "experiments"


def trimmed_experiment(name: str, directory: Path, duration: float, **changes: Any) -> Path:
    """A copy of a shipped experiment with absolute paths, ``duration`` and top-level changes
    (a change to ``None`` removes the key)."""
    source = EXPERIMENTS / f"{name}.yaml"
    data = yaml.safe_load(source.read_text())
    for key in ("model", "parameters"):
        if key in data:
            data[key] = str((source.parent / data[key]).resolve())
    data["duration"] = duration
    # A step starved for the default 1 s on a loaded machine would put the drive in its safe
    # state (the watchdog, tested in test_faults) and part lockstep from the in-process run.
    data.setdefault("plant", {})["command_timeout"] = 30.0
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    path = directory / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def servo_sim_run(experiment: Path, out: Path, *extra: str) -> int:
    """``servo-sim run`` in this process (the orchestrator starts the nodes as subprocesses)."""
    return cli.main(["run", str(experiment), "--out", str(out), "--no-progress", *extra])


# name, shipped experiment, duration in s, changes
CASES = {
    "open_loop_step": ("open_loop_step", 0.2, {}),
    "smc_general": ("smc_general", 0.5, {}),
    "pid_tach_speed": ("pid_speed_ki_sweep", 0.2, {"sweep": None}),
    "lti_position": ("lti_position", 0.2, {}),  # a python-control C(s) in the node shell
}


@pytest.fixture(scope="module", params=list(CASES))
def run_pair(request, tmp_path_factory) -> dict[str, Any]:
    """One experiment run through ROS lockstep and in-process, into two run directories."""
    name, duration, changes = CASES[request.param]
    directory = tmp_path_factory.mktemp(request.param)
    experiment = trimmed_experiment(name, directory, duration, **changes)
    ros = directory / "ros"
    local = directory / "inprocess"
    assert servo_sim_run(experiment, ros, "--timeout", "60") == 0  # reserves its own domain
    assert servo_sim_run(experiment, local, "--in-process") == 0
    return {"case": request.param, "ros": ros, "local": local}


def test_ros_lockstep_equals_in_process_sample_for_sample(run_pair) -> None:
    ros = build_table(read_bag(run_pair["ros"] / "bag"))
    local = build_table(read_bag(run_pair["local"] / "bag"))
    assert list(ros) == list(local)
    assert len(ros["t"]) == len(local["t"]) > 100
    for column, values in local.items():
        if values.dtype == object:  # the `controller` column: node names
            assert ros[column].tolist() == values.tolist(), column
        else:
            np.testing.assert_allclose(ros[column], values, rtol=1e-12, atol=0, err_msg=column)
    if run_pair["case"] != "open_loop_step":
        assert set(ros["controller"].tolist()) == {
            json.loads((run_pair["ros"] / "run.json").read_text())["controller"]["node"]
        }
        # the loop was really closed: the command moved and the law's signals were recorded
        assert np.ptp(ros["voltage_command"]) > 0.1
        assert "error" in ros


def test_bags_read_the_same_in_bulk(run_pair) -> None:
    """What the nodes and the in-process writer record is read as numpy columns, equal to
    rosbags' reading message by message (the faster path must really be taken)."""
    for mode in ("ros", "local"):
        bag = run_pair[mode] / "bag"
        assert_same_run_data(read_bag(bag), read_message_by_message(bag))
        assert {"/clock", "/joint_states"} <= bulk_topics(bag), mode


def _rosbags_counts(bag: Path) -> tuple[Counter, dict[str, list[int]]]:
    """Messages per topic read with rosbags' AnyReader, and the header stamps of the
    /joint_states and /reference messages."""
    counts: Counter = Counter()
    stamps: dict[str, list[int]] = {"/joint_states": [], "/reference": []}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            counts[connection.topic] += 1
            if connection.topic in stamps:
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = msg.header.stamp
                stamps[connection.topic].append(stamp.sec * 1_000_000_000 + stamp.nanosec)
    return counts, stamps


def test_bag_holds_every_reported_message(run_pair) -> None:
    out = run_pair["ros"]
    info = json.loads((out / "run.json").read_text())
    counts, stamps = _rosbags_counts(out / "bag")
    reports = read_bag(out / "bag").reports

    expected_nodes = {"motor_sim", "voltage_source"}
    if run_pair["case"] != "open_loop_step":
        expected_nodes = {"motor_sim", "reference_generator", *info["controllers"]}
    assert set(reports) == expected_nodes
    reported: Counter = Counter()
    for node_counts in reports.values():
        reported.update(node_counts)
    # the bag holds /motor/state as the contract topics it carries, and the batches (the
    # recorder's feed) as the per-step messages of their rows
    feeds = {t for t in reported if t == topics.STATE or t.endswith("/batch")}
    for topic, count in reported.items():
        if topic not in feeds:
            assert counts[topic] == count, topic
    assert reported[topics.STATE] == counts["/joint_states"] == counts["/clock"]
    assert reported[topics.STATE] > reported["/motor/state/batch"] >= reported[topics.STATE] / 20
    # every recorded topic is a reported one, plus one report per node
    assert set(counts) == {*reported, "/servo_sim/publication_report"} - feeds
    assert counts["/servo_sim/publication_report"] == len(expected_nodes)

    assert info["message_counts"] == dict(counts)
    assert info["recording_complete"] is True
    assert info["command_timeouts"] == 0
    assert info["published_counts"] == reports["motor_sim"]
    # A node exits 0 by itself, or (the documented contract, as test_realtime checks) is
    # stopped once it had finished its work: beside a CPU hog a controller once spent over the
    # 6 s grace in rclpy's destroy_node. A crash, or a stop before the work was done, fails.
    stopped = {entry["node"]: entry for entry in info["stopped_after_finish"]}
    failed = {node: code for node, code in info["exit_codes"].items() if code != 0}
    assert set(failed) <= set(stopped), (failed, stopped, info["exit_after_finish_s"])
    assert all(entry["finished_work"] for entry in stopped.values()), stopped
    assert info["ros_domain_id"] in DOMAIN_RANGE  # the run's own, apart from the tests' 215..231
    # lockstep with the EventsExecutor: the plant (and its drivers) on the run's one core
    core = affinity.loop_core(info["ros_domain_id"]) if executor_kind() == "events" else None
    assert info["plant_cpus"] == ([core] if core is not None else sorted(os.sched_getaffinity(0)))

    steps = info["steps"]
    period_ns = round(info["parameters"]["motor_sim"]["period"] * 1e9)
    assert steps == round(info["experiment"]["content"]["duration"] * 1e9 / period_ns)
    assert counts["/joint_states"] == steps + 1
    np.testing.assert_array_equal(
        np.sort(stamps["/joint_states"]), np.arange(steps + 1) * period_ns
    )
    if run_pair["case"] != "open_loop_step":
        # the reference generator answers one step ahead, but never past the run's last step
        assert stamps["/reference"] == stamps["/joint_states"]
        for node in info["controllers"]:
            assert counts[f"/{node}/signals"] == steps + 1


def test_run_directory_layout(run_pair) -> None:
    out = run_pair["ros"]
    info = json.loads((out / "run.json").read_text())
    nodes = set(info["exit_codes"])
    assert {p.stem for p in (out / "params").glob("*.yaml")} == nodes
    assert {p.stem for p in (out / "logs").glob("*.log")} == nodes
    assert (out / "bag" / "metadata.yaml").is_file()
    summary = json.loads((out / SUMMARY_JSON).read_text())
    assert summary["run"] == info["experiment"]["name"]
    assert summary["metrics"]


def test_sweep_writes_one_run_per_value(tmp_path: Path) -> None:
    experiment = trimmed_experiment(
        "pid_speed_ki_sweep", tmp_path, 0.1, sweep={"controllers.0.gains.ki": [100.0, 800.0]}
    )
    out = tmp_path / "sweep"
    assert servo_sim_run(experiment, out, "--in-process") == 0
    variants = sorted(p.name for p in out.iterdir())
    assert variants == ["ki_100.0", "ki_800.0"]
    omega = {}
    for variant, ki in zip(variants, (100.0, 800.0), strict=True):
        run = out / variant
        info = json.loads((run / "run.json").read_text())
        assert info["experiment"]["variant"] == variant
        assert info["controller"]["gains"]["ki"] == ki
        summary = json.loads((run / SUMMARY_JSON).read_text())
        assert summary["run"] == f"{info['experiment']['name']} {variant}"
        data = read_bag(run / "bag")
        assert len(data.joint_states) == 101
        omega[variant] = data.joint_states["velocity"]
    # the swept gain really reached the law: the speed responses differ
    assert np.max(np.abs(omega["ki_100.0"] - omega["ki_800.0"])) > 1e-2


# A fixed --domain-id is safe here: the existing output is refused before a domain is reserved.
@pytest.mark.parametrize(
    "mode", [["--in-process"], ["--domain-id", "1"]], ids=["in-process", "ros"]
)
def test_existing_run_is_refused_unless_overwrite(tmp_path: Path, capsys, mode) -> None:
    experiment = trimmed_experiment("open_loop_step", tmp_path, 0.02)
    out = tmp_path / "run"
    assert servo_sim_run(experiment, out, "--in-process") == 0
    before = (out / "run.json").read_bytes()
    capsys.readouterr()

    assert servo_sim_run(experiment, out, *mode) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(out) in err and "--overwrite" in err
    assert (out / "run.json").read_bytes() == before  # untouched

    if mode == ["--in-process"]:
        assert servo_sim_run(experiment, out, "--in-process", "--overwrite") == 0
        assert (
            json.loads((out / "run.json").read_text())["started_unix"]
            != json.loads(before)["started_unix"]
        )


def test_overwrite_refuses_a_directory_that_is_not_a_run(tmp_path: Path, capsys) -> None:
    experiment = trimmed_experiment("open_loop_step", tmp_path, 0.02)
    out = tmp_path / "precious"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("not a run")
    assert servo_sim_run(experiment, out, "--in-process", "--overwrite") == 2
    err = capsys.readouterr().err
    assert str(out) in err and "not a servo-sim run" in err
    assert keep.read_text() == "not a run"
