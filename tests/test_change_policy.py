"""One change policy for events and parameter changes, through ROS and in-process.

Regression tests for two divergences the two paths had: a ``parameter`` event on the voltage
source or the reference generator crashed the in-process loop with a KeyError (it works through
ROS), and a plant event on a structural setting (``period``) was refused through ROS but applied
in-process. Both kinds of run now give the same outcome and the same samples.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.change_policy import (
    GainChanges,
    ReferenceChanges,
    gain_reason,
    range_reason,
    reference_from_text,
)
from controllers.registry import default_gains, make_law
from motor_sim.change_policy import VoltageSourceChanges, apply_event
from motor_sim.plant_changes import PlantChanges
from motor_sim.profiles import parse_profile_text
from servo_sim.analysis.export import build_table
from servo_sim.experiment import load_experiment
from servo_sim.recording.bag_reader import read_bag
from servo_sim.sim.in_process import run_in_process

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "config/models/inertia.yaml"
# command_timeout: a step starved for 1 s on a loaded machine would put the drive in its safe
# state (the watchdog's job, tested in test_faults) and part the ROS run from the in-process one.
OPEN_LOOP = f"""
name: open_loop_events
model: {MODEL}
duration: 0.2
plant: {{period: 0.001, command_timeout: 30.0, model: {{inertia: 10.0}}}}
source: {{voltage: {{type: constant, value: 1.0}}}}
events:
  - {{t: 0.05, kind: parameter, node: voltage_source, name: profile,
     value: "{{type: constant, value: 3.0}}"}}
  - {{t: 0.1, kind: parameter, node: motor_sim, name: period, value: 0.002}}
  - {{t: 0.12, kind: parameter, node: voltage_source, name: profile, value: ""}}
  - {{t: 0.15, kind: parameter, node: motor_sim, name: voltage_max, value: 2.0}}
"""
CLOSED_LOOP = f"""
name: closed_loop_events
model: {MODEL}
duration: 0.2
plant: {{period: 0.001, command_timeout: 30.0, model: {{inertia: 10.0}}}}
reference: {{quantity: theta, profile: {{type: constant, value: 0.5}}}}
controllers:
  - type: smc
    gains: {{c: 5.0, k: 0.5, inertia: 10.0}}
events:
  - {{t: 0.05, kind: parameter, node: reference_generator, name: profile,
     value: "{{type: constant, value: 1.0}}"}}
  - {{t: 0.1, kind: parameter, node: motor_sim, name: timing_mode, value: realtime}}
  - {{t: 0.12, kind: parameter, node: reference_generator, name: quantity, value: omega}}
"""
EXPECTED = {
    "open_loop_events": [
        (50_000_000, "voltage_source", "applied"),
        (100_000_000, "motor_sim", "rejected: period: cannot change during a run"),
        (
            120_000_000,
            "voltage_source",
            "rejected: profile: empty; give a voltage profile, e.g. {type: constant, value: 0.0}",
        ),
        (150_000_000, "motor_sim", "applied"),
    ],
    "closed_loop_events": [
        (50_000_000, "reference_generator", "applied"),
        (100_000_000, "motor_sim", "rejected: timing_mode: cannot change during a run"),
        (120_000_000, "reference_generator", "rejected: quantity: cannot change during a run"),
    ],
}


def _events_in_bag(bag: Path) -> list[tuple[int, str, str]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/servo_sim/events"]
        for conn, t, raw in reader.messages(connections=conns):
            status = reader.deserialize(raw, conn.msgtype).status[0]
            values = {kv.key: kv.value for kv in status.values}
            out.append((t, status.name, values["result"]))
    return sorted(out)


@pytest.fixture(scope="module", params=["open_loop_events", "closed_loop_events"])
def in_process(request, tmp_path_factory):
    text = OPEN_LOOP if request.param == "open_loop_events" else CLOSED_LOOP
    path = tmp_path_factory.mktemp(request.param) / f"{request.param}.yaml"
    path.write_text(text)
    result = run_in_process(load_experiment(path), path.parent / "run", progress=False)
    return request.param, path, result


def test_in_process_applies_and_refuses_as_the_nodes_do(in_process) -> None:
    name, _, result = in_process
    assert _events_in_bag(result.bag) == EXPECTED[name]
    table = build_table(read_bag(result.bag))
    t_ms = np.round(table["t"] * 1000).astype(int)
    assert np.all(np.diff(t_ms) == 1), "the refused period change must not alter the step"
    if name == "open_loop_events":
        voltage = table["voltage"]
        assert np.all(voltage[t_ms < 50] == 1.0)
        assert np.all(voltage[(t_ms >= 50) & (t_ms < 150)] == 3.0)  # the empty profile refused
        assert np.all(voltage[(t_ms >= 150) & (t_ms < 200)] == 2.0)  # clamped to voltage_max
    else:
        ref = table["theta_ref"]
        assert np.all(ref[t_ms < 50] == 0.5) and np.all(ref[t_ms >= 50] == 1.0)


@pytest.mark.ros
def test_the_same_events_through_ros_give_the_same_run(in_process, tmp_path) -> None:
    name, path, result = in_process
    out = tmp_path / "ros"
    servo_sim = Path(sys.executable).parent / "servo-sim"
    done = subprocess.run(
        [str(servo_sim), "run", str(path), "--out", str(out), "--no-progress", "--timeout", "120"],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "run.json").read_text())["command_timeouts"] == 0
    assert _events_in_bag(out / "bag") == EXPECTED[name]
    a, b = build_table(read_bag(out / "bag")), build_table(read_bag(result.bag))
    assert sorted(a) == sorted(b)
    for column in a:
        if column == "controller":
            assert list(a[column]) == list(b[column])
        else:
            np.testing.assert_array_equal(a[column], b[column], err_msg=column)


def _event(kind: str, node: str, name: str, value) -> SimpleNamespace:
    return SimpleNamespace(kind=kind, node=node, name=name, value=value)


def test_the_plant_ignores_names_it_does_not_own() -> None:
    """use_sim_time is rclpy's: a plant change naming it is left to rclpy, not refused."""
    from servo_sim.paths import config_dir

    model = str(config_dir() / "models" / "inertia.yaml")
    changes = PlantChanges({"model_file": model})
    assert changes.set({"use_sim_time": True}) == ""
    assert changes.set({"period": 0.002}) == "period: cannot change during a run"
    assert changes.set({"period": 0.001}) == ""  # "changed" to its value: no change
    assert "voltage_max" in changes.set({"voltage_max": -1.0})
    assert changes.settings.voltage_max == 12.0


def test_gain_and_reference_changes_are_validated_as_a_whole() -> None:
    law = make_law("pid", {"kp": 1.0})
    gains = GainChanges("pid", law, {"kp": 1.0})
    assert apply_event(gains, _event("parameter", "pid_controller", "kp", 2.0)) == "applied"
    assert law.gains.kp == 2.0
    assert apply_event(gains, _event("parameter", "pid_controller", "nope", 1)) == (
        "rejected: pid_controller has no parameter 'nope'"
    )
    assert apply_event(gains, _event("parameter", "pid_controller", "signals", [])) == (
        "rejected: signals: cannot change during a run"
    )
    reference = ReferenceChanges(
        reference_from_text("{type: constant, value: 0.0}", "theta"), "theta"
    )
    event = _event(
        "reference", "reference_generator", "profile", {"type": "constant", "value": 2.0}
    )
    assert apply_event(reference, event) == "applied"
    assert reference.generator(0.0).theta == 2.0
    assert apply_event(
        reference, _event("parameter", "reference_generator", "profile", "{type: x}")
    ).startswith("rejected: profile")


def test_a_gain_outside_its_declared_range_is_refused_in_process_as_by_the_node() -> None:
    """The node's rclpy refuses a value outside the declared range before the law sees it;
    the in-process loop and the lab (``gain_reason``) refuse it with those words too, and a
    value inside the range goes on to the law's own validation."""
    gains = default_gains("smc")
    changes = GainChanges("smc", make_law("smc", gains), gains)
    outcome = apply_event(changes, _event("parameter", "smc_controller", "c", -1.0))
    assert outcome == "rejected: Parameter c out of range Min: 0.0, Max: 1000000000.0, value: -1.0"
    assert gain_reason("smc", gains, {"c": -1.0}) == range_reason("c", -1.0) == outcome[10:]
    assert gain_reason("smc", gains, {"c": 0.0}) == "SmcGains.c = 0.0: must be > 0"
    assert range_reason("c", 1e9) == "" and gain_reason("smc", gains, {"c": 2}) == ""
    assert changes.law.gains.c == gains["c"]


def test_an_empty_voltage_profile_is_refused_and_the_old_one_kept() -> None:
    source = VoltageSourceChanges(parse_profile_text("profile", "{type: constant, value: 1.0}"))
    assert source.set({"profile": ""}).startswith("profile: empty")
    assert source.profile(0.0).value == 1.0
