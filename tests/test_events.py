"""Scheduled events fire at the right simulation step, take effect there, and are in the bag;
a run through ROS applies them at the same steps as the in-process loop."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from servo_sim.analysis.export import build_table
from servo_sim.experiment import load_experiment
from servo_sim.recording.bag_reader import read_bag
from servo_sim.sim.in_process import run_in_process

ROOT = Path(__file__).resolve().parents[1]
EVENTS_YAML = f"""
name: events
model: {ROOT / "config/models/inertia.yaml"}
duration: DURATION
plant: {{period: 0.001, saturation_enabled: false, initial_position: 0.3, initial_velocity: 1.0,
        model: {{inertia: 10.0}}}}
reference: {{quantity: theta, profile: {{type: sine, amplitude: 1.0, angular_frequency: 1.0}}}}
controllers:
  - type: smc
    gains: {{c: 0.5, k: 0.5, inertia: 10.0}}
  - type: arsmc
    gains: {{c: 15.0, k_s: 15.0, gamma: 200.0, k: 6.01, inertia_min: 5.0, inertia_max: 15.0}}
events:
  - {{t: 0.1, kind: load_torque, step: 2.0}}
  - {{t: 0.2, kind: parameter, node: smc_controller, name: k, value: 2.0}}
  - {{t: 0.3, kind: swap, controller: arsmc_controller}}
  - {{t: 0.4, kind: reference, profile: {{type: constant, value: 0.5}}}}
  - {{t: 0.45, kind: parameter, node: arsmc_controller, name: c, value: -1.0}}
"""


def _events_in_bag(bag: Path) -> list[tuple[int, str, str, str]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/servo_sim/events"]
        for conn, t, raw in reader.messages(connections=conns):
            status = reader.deserialize(raw, conn.msgtype).status[0]
            values = {kv.key: kv.value for kv in status.values}
            out.append((t, status.name, values["kind"], values["result"]))
    return out


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    path = tmp_path_factory.mktemp("events") / "events.yaml"
    path.write_text(EVENTS_YAML.replace("DURATION", "0.5"))
    result = run_in_process(load_experiment(path), path.parent / "run", progress=False)
    return path, result


def test_events_are_recorded_at_their_step(in_process) -> None:
    _, result = in_process
    events = _events_in_bag(result.bag)
    assert [(t, node, kind) for t, node, kind, _ in events] == [
        (100_000_000, "motor_sim", "load_torque"),
        (200_000_000, "smc_controller", "parameter"),
        (300_000_000, "motor_sim", "swap"),
        (400_000_000, "reference_generator", "reference"),
        (450_000_000, "arsmc_controller", "parameter"),
    ]
    assert [r for *_, r in events][:4] == ["applied"] * 4
    assert events[4][3].startswith("rejected: ") and "c" in events[4][3]


def test_events_take_effect_exactly_at_their_step(in_process) -> None:
    _, result = in_process
    table = build_table(read_bag(result.bag))
    t = np.round(table["t"] * 1000).astype(int)
    load = table["load_torque"]
    assert np.all(load[t < 100] == 0.0) and np.all(load[(t >= 100) & (t < 500)] == 2.0)
    controller = table["controller"]
    assert set(controller[t < 300]) == {"smc_controller"}
    assert set(controller[(t >= 300) & (t < 500)]) == {"arsmc_controller"}
    ref = table["theta_ref"]
    np.testing.assert_allclose(ref[t < 400], np.sin(table["t"][t < 400]), rtol=1e-12, atol=1e-15)
    assert np.all(ref[t >= 400] == 0.5)
    # The SMC's switching gain k changed at 0.2 s: u = J (-c e' + theta_d'' - k sign(s)).
    run = read_bag(result.bag)
    u_smc = run["/motor/voltage_command"]
    mask = np.array([f == "smc_controller" for f in u_smc.frame_ids])
    stamps, u = u_smc.stamp_ns[mask], u_smc["value"][mask]
    e_dot = table["error_rate"]
    s = table["sliding_surface"]
    for k in (150, 250):
        gain = 0.5 if k < 200 else 2.0
        expected = 10.0 * (-0.5 * e_dot[k] - np.sin(k * 1e-3) - gain * np.sign(s[k]))
        assert u[stamps == k * 1_000_000][0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.ros
def test_events_through_ros_equal_the_in_process_run(in_process, tmp_path) -> None:
    import subprocess

    path, result = in_process
    out = tmp_path / "ros"
    servo_sim = Path(sys.executable).parent / "servo-sim"
    done = subprocess.run(
        [str(servo_sim), "run", str(path), "--out", str(out), "--no-progress", "--timeout", "120"],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert done.returncode == 0, done.stderr
    a, b = build_table(read_bag(out / "bag")), build_table(read_bag(result.bag))
    for name in a:
        if name == "controller":
            assert list(a[name]) == list(b[name])
        else:
            np.testing.assert_array_equal(a[name], b[name])
    ros_events = [(t, node, kind) for t, node, kind, _ in _events_in_bag(out / "bag")]
    assert ros_events == [(t, node, kind) for t, node, kind, _ in _events_in_bag(result.bag)]
