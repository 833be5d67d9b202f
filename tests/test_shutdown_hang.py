"""No run can hang: a node stuck in its shutdown is stopped, named, and the bag is complete."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from servo_sim.experiment import load_experiments, topology
from servo_sim.orchestration.ros_run import EXIT_GRACE, run_experiment
from servo_sim.recording.bag_reader import read_bag

HELPERS = Path(__file__).parent / "helpers"
ROOT = Path(__file__).resolve().parents[1]
TEN_STEPS = """\
name: ten_steps
parameters: {params}
duration: 0.01
reference:
  quantity: omega
  profile: {{type: step, final: 1.0, start_time: 0.0}}
controllers:
  - type: pid
    gains: {{kp: 1.0, ki: 100.0, kd: 0.01, derivative_time_constant: 0.001, feedback: tach_voltage}}
"""


@pytest.mark.deadline(120)
def test_node_hanging_in_shutdown_is_stopped_and_named(tmp_path, monkeypatch, capsys) -> None:
    exp_file = tmp_path / "ten_steps.yaml"
    exp_file.write_text(TEN_STEPS.format(params=ROOT / "config" / "motor_sim.yaml"))
    monkeypatch.setitem(topology.MODULES, "reference_generator", ["hang_in_shutdown"])
    path = os.pathsep.join(p for p in (str(HELPERS), os.environ.get("PYTHONPATH")) if p)
    monkeypatch.setenv("PYTHONPATH", path)
    (exp,) = load_experiments(exp_file)

    result = run_experiment(exp, tmp_path / "run", progress=False)

    info = json.loads((result.out / "run.json").read_text())
    assert info["failure"] is None
    assert info["recording_complete"] is True
    (stopped,) = info["stopped_after_finish"]
    assert stopped["node"] == "reference_generator"
    assert stopped["signal"] == "SIGKILL"  # SIGINT and SIGTERM did not end it
    assert stopped["finished_work"] is True
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "reference_generator" in ln]
    assert len(lines) == 1
    assert "stopped with SIGKILL" in lines[0] and f"{EXIT_GRACE:g} s" in lines[0]
    # Every other node exited on its own, within the grace.
    exits = info["exit_after_finish_s"]
    assert exits.pop("reference_generator") >= EXIT_GRACE
    assert set(exits) == {"motor_sim", "pid_controller", "recorder"}
    assert max(exits.values()) < EXIT_GRACE
    bag = read_bag(result.bag)
    assert not bag.truncated
    assert info["steps"] == 10
    assert len(bag["/joint_states"]) == info["steps"] + 1
    # The hanging node's own report reached the bag and matches what the bag holds of it.
    assert bag.reports["reference_generator"]["/reference"] == len(bag["/reference"]) > 0
