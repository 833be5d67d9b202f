"""Realtime runs through ROS: the plant steps on wall-clock deadlines with the latest command held,
the driving nodes answer only the newest state, and the run still ends with a complete bag.

Nothing here asserts timing (machines are noisy; rates and jitter are in BENCHMARKS.md): the
tests check what holds on any machine.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from motor_sim.scheduling import fifo_permitted
from servo_sim import cli
from servo_sim.paths import config_dir

EXPERIMENT = config_dir() / "experiments" / "arsmc_motor_1khz.yaml"  # 1 kHz: a realtime rate
#: s simulated: in 0.5 s a controller starved on a loaded machine (a SCHED_FIFO plant spinning
#: on one core, a hog and the suite on the other) once answered no state at all.
DURATION = 1.5
STEPS = 1500


def _realtime_experiment(directory: Path, **plant: object) -> Path:
    data = yaml.safe_load(EXPERIMENT.read_text())
    data["parameters"] = str((EXPERIMENT.parent / data["parameters"]).resolve())
    data["duration"] = DURATION
    data["plant"] = {**data["plant"], "timing_mode": "realtime", **plant}
    path = directory / "realtime.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _plant_finished(out: Path) -> dict:
    lines = (out / "logs" / "motor_sim.stdout").read_text().splitlines()
    return next(json.loads(x) for x in lines if '"plant_finished"' in x)


def _stamps(bag: Path) -> dict[str, list[int]]:
    stamps: dict[str, list[int]] = {"/joint_states": [], "/motor/voltage_command": []}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic in stamps:
                s = reader.deserialize(raw, connection.msgtype).header.stamp
                stamps[connection.topic].append(s.sec * 1_000_000_000 + s.nanosec)
    return stamps


@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("realtime")
    out = directory / "run"
    experiment = _realtime_experiment(directory, realtime_priority=10)
    assert cli.main(["run", str(experiment), "--out", str(out), "--no-progress"]) == 0
    return out


def test_realtime_run_records_every_published_message(realtime_run) -> None:
    info = json.loads((realtime_run / "run.json").read_text())
    assert info["recording_complete"] is True
    # every node exited cleanly, or (a loaded machine) finished its work and was stopped after
    # the run's exit grace, which the run names
    stopped = {entry["node"] for entry in info["stopped_after_finish"]}
    assert all(e["finished_work"] for e in info["stopped_after_finish"]), info
    assert {n for n, code in info["exit_codes"].items() if code != 0} <= stopped, info
    finished = _plant_finished(realtime_run)
    assert finished["steps"] == STEPS  # the whole duration was stepped
    # the watchdog starts with the first step: no safe state while the loop comes up
    assert finished["command_timeouts"] == 0
    # late steps are counted among the steps taken (how many depends on the machine's load)
    assert isinstance(finished["late_steps"], int)
    assert 0 <= finished["late_steps"] <= finished["steps"]
    counts: Counter = Counter()
    with AnyReader([realtime_run / "bag"]) as reader:
        for connection, _, _ in reader.messages():
            counts[connection.topic] += 1
    assert counts["/joint_states"] == STEPS + 1
    # every message the nodes published is in the bag (a topic with none has no entry there)
    assert {t: n for t, n in info["message_counts"].items() if n} == dict(counts)


def test_realtime_commands_answer_published_states_once(realtime_run) -> None:
    stamps = _stamps(realtime_run / "bag")
    commands = np.array(stamps["/motor/voltage_command"])
    assert len(commands) > 0  # the loop closed (how many states a loaded machine answers varies)
    # each command answers a published state, at most once (stale states are skipped)
    assert set(commands.tolist()) <= set(stamps["/joint_states"])
    assert len(set(commands.tolist())) == len(commands)
    log = (realtime_run / "logs" / "arsmc_controller.stdout").read_text()
    assert "Traceback" not in log


def test_realtime_priority_is_applied_or_refused_with_a_warning(realtime_run) -> None:
    finished = _plant_finished(realtime_run)
    if fifo_permitted():
        assert finished["realtime_priority"] == 10
    else:
        assert finished["realtime_priority"] == 0
        assert "SCHED_FIFO refused" in (realtime_run / "logs" / "motor_sim.log").read_text()
