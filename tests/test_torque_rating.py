"""Table 2's 1.8 N m continuous gear-output rating: the drive torque past it is reported in
run.json (in-process and through ROS, the same numbers) and on /diagnostics over real DDS,
and a run within it reports nothing; the counts are checked against the recorded current."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader

from motor_sim.plant_changes import PlantChanges
from motor_sim.plant_settings import PlantError, resolve_settings
from motor_sim.torque_rating import OK, WARN, TorqueRating, run_summary, summarize
from servo_sim import cli
from servo_sim.analysis.loaded_run import load_run
from servo_sim.paths import config_dir

EXPERIMENTS = config_dir() / "experiments"
RATING = 1.8  # N m, Table 2
LABEL = "motor_sim: gear output torque"


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=1, max_size=60),
    st.floats(0.1, 4.0),
)
def test_step_by_step_equals_the_whole_run_at_once(torques, limit) -> None:
    rating = TorqueRating(limit, 1e-3)
    for value in torques:
        rating.add(value)
    whole = summarize(np.array(torques), limit, 1e-3)
    assert rating.summary() == whole
    over = [abs(v) > limit for v in torques[:-1]]  # each sample counts for the step it starts
    assert whole["time_over_s"] == sum(over) * 1e-3
    assert whole["max_abs_Nm"] == max(abs(v) for v in torques)


def test_the_level_warns_from_the_first_sample_past_the_rating_until_reported() -> None:
    rating = TorqueRating(RATING, 1e-3)
    rating.add(1.0)
    assert rating.level() == OK and not rating.changed()
    rating.add(-2.0)  # past the rating in either direction
    assert rating.changed() and rating.level() == WARN
    level, message, values = rating.report()
    assert level == WARN and "beyond its 1.8 N m" in message
    assert float(values["max_abs_Nm"]) == 2.0 and float(values["limit_Nm"]) == RATING
    rating.add(1.0)
    assert rating.changed() and rating.report()[0] == OK  # back within: reported at once
    assert rating.summary()["time_over_s"] == pytest.approx(1e-3)


def test_the_rating_is_a_plant_parameter_fixed_for_the_run() -> None:
    params = {"model_file": str(config_dir() / "models" / "dc_motor.yaml")}
    assert resolve_settings(params).output_torque_rating == RATING
    with pytest.raises(PlantError, match="output_torque_rating"):
        resolve_settings({**params, "output_torque_rating": -1.0})
    assert "output_torque_rating" in PlantChanges(params).set({"output_torque_rating": 3.0})
    assert run_summary(np.ones(3), 0.0, 1e-3) is None  # 0 turns the report off
    assert run_summary(np.full(3, np.nan), RATING, 1e-3) is None  # a model without torque


def _load_step_experiment(directory: Path, loads: list[float], duration: float = 0.15) -> Path:
    """pid_speed_load_step.yaml at 1 kHz, shortened, its load step at 0.05 s swept."""
    source = EXPERIMENTS / "pid_speed_load_step.yaml"
    data = yaml.safe_load(source.read_text())
    data["parameters"] = str((source.parent / data["parameters"]).resolve())
    data["duration"] = duration
    data["plant"] = {"period": 0.001, "command_timeout": 30.0}
    data["events"][0]["t"] = 0.05
    data["sweep"] = {"events.0.step": loads}
    path = directory / "load_step.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _independent(run_dir: Path) -> tuple[float, float]:
    """Max |eta n k i| and the time past the rating, from the recorded current (each sample
    held over its step)."""
    run = load_run(run_dir)
    values = run.info["model_values"]
    k = values["gear_efficiency"] * values["gear_ratio"] * values["torque_constant"]
    torque = np.abs(k * run.table["current"])
    period = run.info["parameters"]["motor_sim"]["period"]
    return float(torque.max()), float(np.count_nonzero(torque[:-1] > RATING)) * period


def _diagnostics(bag: Path) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        return [
            s
            for conn, _, raw in reader.messages(connections=conns)
            for s in reader.deserialize(raw, conn.msgtype).status
        ]


def test_in_process_runs_report_torque_past_the_rating_and_none_within(tmp_path) -> None:
    experiment = _load_step_experiment(tmp_path, [0.9, 2.5])
    out = tmp_path / "local"
    assert cli.main(["run", str(experiment), "--out", str(out), "--in-process",
                     "--no-progress"]) == 0  # fmt: skip
    within = json.loads((out / "step_0.9" / "run.json").read_text())["torque_rating"]
    beyond = json.loads((out / "step_2.5" / "run.json").read_text())["torque_rating"]
    assert within["limit_Nm"] == beyond["limit_Nm"] == RATING
    assert within["time_over_s"] == 0.0 and 0.9 < within["max_abs_Nm"] < RATING
    # the 2.5 N m load is held from 0.05 s on: past the rating nearly all of the remaining 0.1 s
    assert 0.09 < beyond["time_over_s"] <= 0.1 and beyond["max_abs_Nm"] > 2.5
    for name, got in (("step_0.9", within), ("step_2.5", beyond)):
        peak, over = _independent(out / name)
        assert got["max_abs_Nm"] == pytest.approx(peak, rel=1e-12)
        assert got["time_over_s"] == pytest.approx(over, rel=1e-12)


def test_the_general_model_has_no_rated_gear() -> None:
    from servo_sim.experiment import load_experiments

    for name in ("smc_general", "arsmc_general"):
        (exp,) = load_experiments(EXPERIMENTS / f"{name}.yaml")
        assert exp.plant_settings.output_torque_rating == 0.0, name


@pytest.mark.ros
def test_through_ros_the_drive_reports_the_overload_on_diagnostics_and_in_run_json(
    tmp_path,
) -> None:
    experiment = _load_step_experiment(tmp_path, [0.9, 2.5])
    ros, local = tmp_path / "ros", tmp_path / "local"
    assert cli.main(["run", str(experiment), "--out", str(ros), "--no-progress",
                     "--timeout", "120"]) == 0  # fmt: skip
    assert cli.main(["run", str(experiment), "--out", str(local), "--in-process",
                     "--no-progress"]) == 0  # fmt: skip
    for name in ("step_0.9", "step_2.5"):
        got = json.loads((ros / name / "run.json").read_text())
        expected = json.loads((local / name / "run.json").read_text())
        assert got["mode"] != expected["mode"]
        assert got["torque_rating"] == expected["torque_rating"], name  # the same samples
    # /diagnostics as the recorder received it from the plant over DDS
    beyond = [s for s in _diagnostics(ros / "step_2.5" / "bag") if s.name == LABEL]
    within = [s for s in _diagnostics(ros / "step_0.9" / "bag") if s.name == LABEL]
    assert beyond and within
    assert all(s.level == OK for s in within)
    warned = [s for s in beyond if s.level == WARN]
    assert warned and "beyond its 1.8 N m continuous rating" in warned[0].message
    last = {kv.key: float(kv.value) for kv in beyond[-1].values}
    assert last == {
        "limit_Nm": RATING,
        "max_abs_Nm": json.loads((ros / "step_2.5" / "run.json").read_text())["torque_rating"][
            "max_abs_Nm"
        ],
        "time_over_s": pytest.approx(_independent(ros / "step_2.5")[1], rel=1e-12),
    }
    # the drive's own status is still first and unchanged by the rating
    assert _diagnostics(ros / "step_2.5" / "bag")[0].name == "motor_sim: drive"
