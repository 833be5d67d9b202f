"""Faults through real processes: the command watchdog and its safe states, bad commands,
nodes dying or stopped during ``servo-sim run``, and two runs at once on one machine."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from servo_sim.recording.bag_reader import read_bag

ROOT = Path(__file__).resolve().parents[1]
DC_MOTOR = ROOT / "config" / "models" / "dc_motor.yaml"
SERVO_SIM = Path(sys.executable).parent / "servo-sim"
K_N = 81 * 0.0168  # back-EMF constant at the output shaft, V s/rad


def drive_plant(rclpy_context, start_process, wait_until, params: dict, command_for_step) -> dict:
    """Run the plant node against this test acting as its controller and its recorder.

    ``command_for_step(k)`` gives the command for step k, or None to stay silent. Returns the
    received voltages and diagnostics and the plant's final event.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from motor_sim.ros import messages, qos
    from motor_sim.ros.executors import release

    args = [sys.executable, "-m", "motor_sim.ros.plant_node", "--ros-args"]
    base = {
        "model_file": str(DC_MOTOR),
        "wait_for_subscribers": 1,
        "duration": 0.05,
        "command_timeout": 0.3,
    }
    for name, value in {**base, **params}.items():
        args += ["-p", f"{name}:={value}"]
    node = Node("fault_probe", context=rclpy_context)
    got: dict = {"voltage": {}, "frame": {}, "omega": {}, "diag": []}
    pub = node.create_publisher(Vector3Stamped, "/motor/voltage_command", qos.LOCKSTEP)

    def on_state(msg) -> None:
        ns = messages.stamp_ns(msg.header.stamp)
        got["omega"][ns] = msg.velocity[0]
        k = round(ns / 1e6)
        command = command_for_step(k)
        if command is not None:
            out = Vector3Stamped()
            out.header.stamp = msg.header.stamp
            out.header.frame_id = "fault_probe"
            out.vector.x = command
            pub.publish(out)

    def on_voltage(msg) -> None:
        ns = messages.stamp_ns(msg.header.stamp)
        got["voltage"][ns] = msg.vector.x
        got["frame"][ns] = msg.header.frame_id

    node.create_subscription(JointState, "/joint_states", on_state, qos.LOCKSTEP)
    node.create_subscription(Vector3Stamped, "/motor/voltage", on_voltage, qos.LOCKSTEP)
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m.status[0]), qos.LOCKSTEP
    )
    for topic, kind in (
        ("/clock", Clock),
        ("/motor/tach_voltage", Vector3Stamped),
        ("/motor/current", Vector3Stamped),
    ):
        node.create_subscription(kind, topic, lambda m: None, qos.LOCKSTEP)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    proc = start_process(args)
    try:
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        assert proc.poll() == 0, proc.stderr.read()
        events = [
            json.loads(line) for line in proc.stdout.read().splitlines() if line.startswith("{")
        ]
        got["finished"] = next(e for e in events if e["event"] == "plant_finished")
        got["events"] = events
        got["stderr"] = proc.stderr.read()
        counts = got["finished"]["counts"]

        def all_taken() -> bool:  # the plant waited for our acknowledgements: all is queued
            executor.spin_once(timeout_sec=0.02)
            return (
                len(got["voltage"]) >= counts["/motor/voltage"]
                and len(got["diag"]) >= counts["/diagnostics"]
            )

        wait_until(all_taken, 10.0, f"the {counts} messages the plant reported")
    finally:
        release(executor, node)
        node.destroy_node()
    return got


@pytest.mark.parametrize("safe_state", ["coast", "brake"])
def test_watchdog_applies_the_safe_state_and_resumes(
    rclpy_context, start_process, wait_until, safe_state: str
) -> None:
    silent = {20, 21}
    got = drive_plant(
        rclpy_context,
        start_process,
        wait_until,
        {"safe_state": safe_state},
        lambda k: None if k in silent else 3.0,
    )
    for k in silent:
        applied_at = (k + 1) * 1_000_000  # the voltage held over step k, reported at k+1
        assert got["frame"][applied_at] == ""
        expected = K_N * got["omega"][k * 1_000_000] if safe_state == "coast" else 0.0
        assert got["voltage"][applied_at] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert got["voltage"][23 * 1_000_000] == 3.0
    assert got["frame"][23 * 1_000_000] == "fault_probe"
    assert got["finished"]["command_timeouts"] == len(silent)
    levels = [s.level[0] for s in got["diag"]]
    error = levels.index(2)
    assert f"safe state ({safe_state})" in got["diag"][error].message
    assert 0 in levels[error + 1 :], "the status returns to OK when commands resume"
    kinds = [e["event"] for e in got["events"]]
    assert kinds.index("safe_state") < kinds.index("commands_resumed")


def test_non_finite_commands_are_rejected_and_large_ones_clamped(
    rclpy_context, start_process, wait_until
) -> None:
    bad = {10: math.nan, 11: math.inf, 12: -math.inf, 13: 1e6}
    got = drive_plant(
        rclpy_context, start_process, wait_until, {"voltage_max": 12.0}, lambda k: bad.get(k, 2.0)
    )
    for k in (10, 11, 12):
        assert got["voltage"][(k + 1) * 1_000_000] == 2.0  # the last valid voltage held
    assert got["voltage"][14 * 1_000_000] == 12.0
    assert all(math.isfinite(v) for v in got["voltage"].values())
    assert (got["finished"]["rejected_commands"], got["finished"]["clamped_commands"]) == (3, 1)
    warn = [s for s in got["diag"] if s.level[0] == 1]
    assert warn and "3 non-finite rejected, 1 clamped" in warn[-1].message
    assert "non-finite command" in got["stderr"]


def _experiment(
    tmp_path: Path, duration: float, name: str = "faults", model: str = "inertia"
) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"""
name: {name}
model: {ROOT / "config" / "models" / (model + ".yaml")}
duration: {duration}
plant: {{period: 0.001, saturation_enabled: false, initial_position: 0.3}}
reference: {{quantity: theta, profile: {{type: sine, amplitude: 1.0, angular_frequency: 1.0}}}}
controllers:
  - type: smc
    gains: {{c: 0.5, k: 0.5, inertia: 1.0}}
""")
    return path


def _start_run(exp: Path, out: Path) -> subprocess.Popen[str]:
    """``servo-sim run`` in a domain it reserves itself for the whole run."""
    return subprocess.Popen(
        [str(SERVO_SIM), "run", str(exp), "--out", str(out), "--no-progress", "--timeout", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _sim_time(out: Path) -> float:
    try:
        lines = (out / "logs" / "motor_sim.stdout").read_text().splitlines()
    except OSError:
        return 0.0
    times = [json.loads(ln)["t"] for ln in lines if '"progress"' in ln]
    return times[-1] if times else 0.0


def _kill_node(run: subprocess.Popen[str], module: str, sig: int) -> None:
    """Send ``sig`` to the one node process of ``run`` running ``module`` (found by parent pid
    and command line, never by a pattern over every process)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue  # a process that just exited
        if ppid == run.pid and module.encode() in cmdline:
            os.kill(int(stat.parent.name), sig)
            return
    pytest.fail(f"no {module} process under servo-sim run (pid {run.pid})")


def _plant_topics_complete(bag: Path) -> dict:
    run = read_bag(bag)
    plant = run.reports["motor_sim"]
    for topic, count in plant.items():
        if topic in run:
            assert len(run[topic]) == count, topic
    return plant


def test_controller_killed_mid_run_fails_safe_and_keeps_the_bag(tmp_path, wait_until) -> None:
    out = tmp_path / "run"
    proc = _start_run(_experiment(tmp_path, 30.0), out)
    wait_until(lambda: _sim_time(out) > 0.3, 60, "the run to get going")
    _kill_node(proc, "controllers.ros.controller_node", signal.SIGKILL)
    code = proc.wait(timeout=90)
    stderr = proc.stderr.read()
    assert code == 1
    assert "smc_controller" in stderr and "SIGKILL" in stderr
    assert "safe state" in stderr
    assert "Traceback" not in stderr
    info = json.loads((out / "run.json").read_text())
    assert info["command_timeouts"] >= 1
    counts = _plant_topics_complete(out / "bag")
    assert counts["/joint_states"] == info["steps"] + 1


def test_recorder_killed_leaves_a_readable_truncated_bag(tmp_path, wait_until) -> None:
    out = tmp_path / "run"
    proc = _start_run(_experiment(tmp_path, 30.0), out)
    wait_until(lambda: _sim_time(out) > 2.0, 60, "the run to record a while")
    _kill_node(proc, "servo_sim.recording.recorder_node", signal.SIGKILL)
    assert proc.wait(timeout=90) == 1
    assert "recorder" in proc.stderr.read()
    run = read_bag(out / "bag")
    assert run.truncated
    assert len(run["/joint_states"]) > 500  # at most about a second of data lost
    export = subprocess.run(
        [str(SERVO_SIM), "export", str(out / "bag"), "--csv", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
    )
    assert export.returncode == 0
    assert "truncated" in export.stdout


def test_plant_killed_stops_the_controllers_and_the_run_reports_it(tmp_path, wait_until) -> None:
    out = tmp_path / "run"
    proc = _start_run(_experiment(tmp_path, 30.0), out)
    wait_until(lambda: _sim_time(out) > 0.3, 60, "the run to get going")
    _kill_node(proc, "motor_sim.ros.plant_node", signal.SIGKILL)
    assert proc.wait(timeout=90) == 1
    stderr = proc.stderr.read()
    assert "motor_sim" in stderr and "SIGKILL" in stderr
    info = json.loads((out / "run.json").read_text())
    assert info["exit_codes"]["motor_sim"] == -signal.SIGKILL
    assert all(code is not None for code in info["exit_codes"].values())


def test_ctrl_c_stops_every_node_and_leaves_a_complete_bag(tmp_path, wait_until) -> None:
    out = tmp_path / "run"
    proc = _start_run(_experiment(tmp_path, 30.0), out)
    wait_until(lambda: _sim_time(out) > 0.5, 60, "the run to get going")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    info = json.loads((out / "run.json").read_text())
    assert info["interrupted"] and info["recording_complete"]
    assert set(info["exit_codes"].values()) == {0}
    run = read_bag(out / "bag")
    assert not run.truncated
    for node, counts in run.reports.items():
        for topic, count in counts.items():
            if topic in run:
                assert len(run[topic]) >= count, (node, topic)
    _plant_topics_complete(out / "bag")


def test_two_runs_at_once_never_see_each_other(tmp_path) -> None:
    a = _experiment(tmp_path, 1.0, "motor_run", model="dc_motor")
    b = _experiment(tmp_path, 1.5, "inertia_run")
    procs = [
        subprocess.Popen(
            [
                str(SERVO_SIM),
                "run",
                str(exp),
                "--out",
                str(tmp_path / name),
                "--no-progress",
                "--timeout",
                "120",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for exp, name in ((a, "a"), (b, "b"))
    ]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read()
    ra, rb = read_bag(tmp_path / "a" / "bag"), read_bag(tmp_path / "b" / "bag")
    assert len(ra["/joint_states"]) == 1001 and len(rb["/joint_states"]) == 1501
    assert ra.has_data("/motor/current") and not rb.has_data("/motor/current")
    for run, steps in ((ra, 1001), (rb, 1501)):
        stamps = run["/clock"].stamp_ns
        assert len(stamps) == steps and len(set(stamps.tolist())) == steps
    ia = json.loads((tmp_path / "a" / "run.json").read_text())
    ib = json.loads((tmp_path / "b" / "run.json").read_text())
    assert ia["ros_domain_id"] != ib["ros_domain_id"]
