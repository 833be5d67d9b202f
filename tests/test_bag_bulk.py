"""Bulk CDR serialisation and the one-pass MCAP writer give rosbags' bytes exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from motor_sim import topics
from servo_sim.experiment import load_experiment
from servo_sim.recording import bag_writer as bw
from servo_sim.recording import cdr_bulk as cdr
from servo_sim.results.rundir import plant_outputs
from servo_sim.sim.in_process import write_trace, write_trace_messages
from servo_sim.sim.loop import simulate

ROOT = Path(__file__).resolve().parents[1]
# Events of every kind (a swap changes the voltage's frame id), two controllers, a load torque.
EXPERIMENT = f"""
name: bulk
model: {ROOT / "config/models/inertia.yaml"}
duration: 3.0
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

RNG = np.random.default_rng(7)
NS = np.array([0, 999_999_999, 1_000_000_000, 12_345_678_901, 3 * 10**12 + 5])
VALUES = np.array([0.0, -1.5, math.nan, 1e300, RNG.normal()])


def _rosbags(msg, msgtype: str) -> bytes:
    return bw.serialize(msg, msgtype)


CASES = {
    "clock": (cdr.clock(), {}, lambda ns, v: bw.clock(ns), "rosgraph_msgs/msg/Clock"),
    "vector3 no frame": (cdr.vector3_stamped(""), {"x": VALUES},
                         lambda ns, v: bw.scalar(ns, v), "geometry_msgs/msg/Vector3Stamped"),
    "vector3 frame": (cdr.vector3_stamped("arsmc_controller"), {"x": VALUES},
                      lambda ns, v: bw.scalar(ns, v, "arsmc_controller"),
                      "geometry_msgs/msg/Vector3Stamped"),
    "joint state": (cdr.joint_state([topics.OUTPUT_JOINT]),
                    {"position.0": VALUES, "velocity.0": -VALUES, "effort.0": VALUES * 2},
                    lambda ns, v: bw.joint_state(ns, v, -v, v * 2), "sensor_msgs/msg/JointState"),
    "signals": (cdr.joint_state(["u", "sigma_abc"], empty=("velocity", "effort")),
                {"position.0": VALUES, "position.1": VALUES + 1},
                lambda ns, v: bw.named_values(ns, ["u", "sigma_abc"], [v, v + 1]),
                "sensor_msgs/msg/JointState"),
    "reference": (cdr.joint_trajectory(topics.OUTPUT_JOINT),
                  {"theta": VALUES, "omega": VALUES / 3, "accel": -VALUES},
                  lambda ns, v: bw.reference(ns, v, v / 3, -v),
                  "trajectory_msgs/msg/JointTrajectory"),
    "wrench": (cdr.wrench_torque(), {"torque_z": VALUES},
               lambda ns, v: bw.wrench_torque(ns, v), "geometry_msgs/msg/WrenchStamped"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_bulk_cdr_equals_rosbags_serializer(case: str) -> None:
    layout, values, make, msgtype = CASES[case]
    rows = layout.fill(len(NS), {**cdr.stamps(NS), **values})
    for i, (ns, v) in enumerate(zip(NS.tolist(), VALUES.tolist(), strict=True)):
        assert rows[i].tobytes() == _rosbags(make(ns, v), msgtype), f"{case}, message {i}"


def test_bulk_bag_is_byte_equal_to_the_message_by_message_bag(tmp_path: Path) -> None:
    path = tmp_path / "bulk.yaml"
    path.write_text(EXPERIMENT)
    exp = load_experiment(path)
    trace = simulate(exp)
    assert len(trace.events) == 5 and trace.load_torque is not None
    assert len(set(trace.source)) == 3  # "", smc_controller, arsmc_controller
    outputs = plant_outputs(exp)
    fast = write_trace(exp, trace, tmp_path / "fast" / "bag", outputs)
    slow = write_trace_messages(exp, trace, tmp_path / "slow" / "bag", outputs)
    assert fast == slow
    for name in ("bag.mcap", "metadata.yaml"):
        a = (tmp_path / "fast" / "bag" / name).read_bytes()
        assert a == (tmp_path / "slow" / "bag" / name).read_bytes(), name
    assert len(a := (tmp_path / "fast" / "bag" / "bag.mcap").read_bytes()) > 3 * 2**20, len(a)


def test_event_and_report_bytes_equal_rosbags_serializer() -> None:
    from motor_sim.events import Event

    event = Event(0.25, "parameter", "smc_controller", "k", 2.0, "smc k -> 2")
    for result in ("applied", "rejected: k must be > 0"):
        msg = bw.event_record(250_000_000, "smc_controller", event, result)
        assert bw.event_bytes(250_000_000, "smc_controller", event, result) == _rosbags(
            msg, "diagnostic_msgs/msg/DiagnosticArray"
        )
    counts = {"/joint_states": 10001, "/clock": 10001, "/motor/voltage": 7}
    assert bw.report_bytes("motor_sim", counts) == _rosbags(
        bw.report("motor_sim", counts), bw.REPORT_TYPE
    )
