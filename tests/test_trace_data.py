"""The in-process run's in-memory RunData equals what reading its bag back gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from servo_sim.analysis.export import build_table
from servo_sim.analysis.loaded_run import load_run
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import load_experiment
from servo_sim.recording.bag_reader import read_bag
from servo_sim.sim.in_process import run_in_process

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "config" / "experiments"
EVENTS = f"""
name: mem
model: {ROOT / "config/models/inertia.yaml"}
duration: 0.6
plant: {{period: 0.001, saturation_enabled: false, initial_position: 0.3, model: {{inertia: 10.0}}}}
reference: {{quantity: theta, profile: {{type: sine, amplitude: 1.0, angular_frequency: 1.0}}}}
controllers:
  - type: smc
    gains: {{c: 0.5, k: 0.5, inertia: 10.0}}
  - type: arsmc
    gains: {{c: 15.0, k_s: 15.0, gamma: 200.0, k: 6.01, inertia_min: 5.0, inertia_max: 15.0}}
events:
  - {{t: 0.1, kind: load_torque, step: 2.0}}
  - {{t: 0.3, kind: swap, controller: arsmc_controller}}
"""


def _same(a, b, where: str) -> None:
    assert a.topic == b.topic and a.msgtype == b.msgtype, where
    np.testing.assert_array_equal(a.stamp_ns, b.stamp_ns, err_msg=where)
    np.testing.assert_array_equal(a.log_time_ns, b.log_time_ns, err_msg=where)
    assert a.frame_ids == b.frame_ids, where
    assert sorted(a.fields) == sorted(b.fields), where
    for name in a.fields:
        np.testing.assert_array_equal(a.fields[name], b.fields[name], err_msg=f"{where}.{name}")


def _experiment(name: str, tmp_path: Path):
    if name == "events":
        path = tmp_path / "events.yaml"
        path.write_text(EVENTS)
        return load_experiment(path)
    from servo_sim.sim.batch import variant

    exp = load_experiment(EXPERIMENTS / f"{name}.yaml")
    return variant(exp, plant={"duration": min(exp.duration, 0.5)})


@pytest.mark.parametrize("name", ["events", "arsmc_motor", "open_loop_step", "arsmc_general"])
def test_in_memory_run_data_equals_the_bag_read_back(name: str, tmp_path: Path) -> None:
    result = run_in_process(_experiment(name, tmp_path), tmp_path / "run", progress=False)
    mem, disk = result.data, read_bag(result.bag)
    assert sorted(mem.series) == sorted(disk.series)
    for topic in disk.series:
        _same(mem.series[topic], disk.series[topic], topic)
    assert mem.reports == disk.reports
    assert mem.topic_types == disk.topic_types
    assert mem.truncated == disk.truncated
    a, b = build_table(mem), build_table(disk)
    assert list(a) == list(b)
    for column in b:
        np.testing.assert_array_equal(a[column], b[column], err_msg=column)
    run_mem, run_disk = load_run(result.out, data=mem), load_run(result.out)
    assert compute_metrics(run_mem.table, run_mem.info) == compute_metrics(
        run_disk.table, run_disk.info
    )
