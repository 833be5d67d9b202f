"""Hot swap: two controllers answer every step of a ROS run on the DC motor; mid-run the plant's
``command_source`` parameter is switched from one to the other through its set_parameters service.

The run (``servo-sim run`` as a subprocess, in a domain of its own) is followed through the plant's
progress lines in ``DIR/logs/motor_sim.stdout``; the parameter is set from a private rclpy Context
in the run's domain.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from servo_sim.analysis.export import build_table
from servo_sim.orchestration.domains import reserve_domain
from servo_sim.paths import config_dir
from servo_sim.recording.bag_reader import read_bag

FIRST = "pid_controller"
SECOND = "smc_controller"
#: s of simulated time: far more than the test needs, so the swap does not race the end of the
#: run; the test stops the run (Ctrl-C) once the plant is RUN_ON s past the swap. The plant
#: reports progress every 1 % of the run (0.2 s here), which bounds the timing checks below.
DURATION = 20.0
PROGRESS_STEP = DURATION / 100
SWAP_AFTER = 0.6  # s: the swap is requested once the plant passed this time
RUN_ON = 0.5  # s of simulated time recorded after the swap was acknowledged


def swap_experiment(directory: Path) -> Path:
    """A PID speed loop on omega (active) and a voltage-referred SMC alongside, tracking sin t."""
    data = {
        "name": "hot_swap",
        "description": "PID on omega first, then the SMC, swapped mid-run",
        "parameters": str(config_dir() / "motor_sim.yaml"),
        "duration": DURATION,
        # A parameter client joining the graph mid-run has stalled a controller for ~2 s on a
        # loaded machine (seen in CI); the watchdog gets room so the swap itself is tested.
        "plant": {
            "period": 0.001,
            "saturation_enabled": True,
            "voltage_max": 12.0,
            "command_timeout": 5.0,
        },
        "reference": {
            "quantity": "theta",
            "profile": {"type": "sine", "amplitude": 1.0, "angular_frequency": 1.0},
        },
        "controllers": [
            {"type": "pid", "gains": {"kp": 2.0, "ki": 20.0, "kd": 0.0, "feedback": "omega"}},
            {
                "type": "smc",
                "design": {"voltage_referred": True},
                "gains": {
                    "c": 5.0,
                    "k": 300.0,
                    "boundary_layer": "sat",
                    "boundary_width": 0.05,
                    "u_min": -12.0,
                    "u_max": 12.0,
                },
            },
        ],
        "active": FIRST,
    }
    path = directory / "hot_swap.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture
def held_domain():
    """A domain in 1..100 held for the whole test and handed to the run (never released)."""
    with reserve_domain() as reservation:
        yield reservation


def progress_time(stdout_log: Path) -> float:
    """The latest simulated time the plant reported on stdout (-1 before the first line)."""
    if not stdout_log.is_file():
        return -1.0
    latest = -1.0
    for line in stdout_log.read_text().splitlines():
        try:
            event = json.loads(line)
        except json.JSONDecodeError:
            continue  # a partly written last line
        if event.get("event") == "progress":
            latest = max(latest, float(event["t"]))
    return latest


def call(node, executor, srv_type, service: str, request, timeout: float = 10.0):
    """Call a service from ``node`` and return the response (fails the test on a timeout)."""
    client = node.create_client(srv_type, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            pytest.fail(f"service {service} not available within {timeout} s")
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            pytest.fail(f"no answer from {service} within {timeout} s")
        return future.result()
    finally:
        node.destroy_client(client)


def set_command_source(domain_id: int, source: str) -> tuple[bool, str, str]:
    """Set motor_sim's command_source in ``domain_id``; (successful, reason, value read back)."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = rclpy.create_node("hot_swap_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        request = SetParameters.Request(
            parameters=[
                Parameter("command_source", Parameter.Type.STRING, source).to_parameter_msg()
            ]
        )
        (result,) = call(
            node, executor, SetParameters, "/motor_sim/set_parameters", request
        ).results
        got = call(
            node,
            executor,
            GetParameters,
            "/motor_sim/get_parameters",
            GetParameters.Request(names=["command_source"]),
        )
        executor.shutdown()
        node.destroy_node()
        return result.successful, result.reason, got.values[0].string_value
    finally:
        rclpy.try_shutdown(context=context)


def test_command_source_swap_mid_run(
    tmp_path: Path, start_process, wait_until, ros_env, held_domain
):
    experiment = swap_experiment(tmp_path)
    out = tmp_path / "run"
    domain = held_domain.domain_id
    env, pass_fds = held_domain.handed_to_child(ros_env)
    proc = start_process(
        [
            str(Path(sys.executable).parent / "servo-sim"),
            "run",
            str(experiment),
            "--out",
            str(out),
            "--no-progress",
            "--domain-id",
            str(domain),
            "--timeout",
            "300",
        ],
        env=env,
        pass_fds=pass_fds,
    )
    stdout_log = out / "logs" / "motor_sim.stdout"
    wait_until(
        lambda: progress_time(stdout_log) >= SWAP_AFTER or proc.poll() is not None,
        timeout=60,
        what=f"the plant to pass t = {SWAP_AFTER} s",
    )
    assert proc.poll() is None, "the run ended before the swap"
    before = progress_time(stdout_log)
    successful, reason, value = set_command_source(domain, SECOND)
    after = progress_time(stdout_log)
    assert successful, reason
    assert value == SECOND
    wait_until(
        lambda: progress_time(stdout_log) >= after + RUN_ON or proc.poll() is not None,
        timeout=60,
        what=f"the plant to run {RUN_ON} s past the swap",
    )
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    info = json.loads((out / "run.json").read_text())
    assert info["interrupted"] is True
    assert info["command_timeouts"] == 0
    assert info["recording_complete"] is True

    data = read_bag(out / "bag")
    table = build_table(data)
    controller = table["controller"].tolist()
    changes = [k for k in range(1, len(controller)) if controller[k] != controller[k - 1]]
    assert len(changes) == 1, f"controller column changes at rows {changes}"
    k = changes[0]
    assert controller[0] == FIRST and controller[k] == SECOND
    assert set(controller[:k]) == {FIRST} and set(controller[k:]) == {SECOND}
    t = table["t"]
    # applied at a step boundary after the request and by the time the answer came back; the
    # plant prints progress every 1 % of the run, hence the margin on the late side
    assert before <= t[k] <= after + PROGRESS_STEP

    for column in ("voltage_command", "voltage"):
        assert np.isfinite(table[column][:-1]).all(), column
    assert np.isnan(table["voltage"][-1])  # nothing applied after the last sample

    # the row of the switch holds the second controller's own command of that step
    commands = data["/motor/voltage_command"]
    frames = np.array(commands.frame_ids)
    assert set(frames.tolist()) == {FIRST, SECOND}
    for node in (FIRST, SECOND):  # both answered every step
        np.testing.assert_array_equal(
            np.sort(commands.stamp_ns[frames == node]), data.joint_states.stamp_ns
        )
    stamp = data.joint_states.stamp_ns[k]
    second = commands["value"][(frames == SECOND) & (commands.stamp_ns == stamp)]
    first = commands["value"][(frames == FIRST) & (commands.stamp_ns == stamp)]
    assert table["voltage_command"][k] == second[0]
    assert second[0] != first[0]  # so the check tells the two apart
    # and the drive applied it (clamped to 12 V)
    assert table["voltage"][k] == np.clip(second[0], -12.0, 12.0)
    # before the switch, the first controller's commands were applied
    previous = commands["value"][
        (frames == FIRST) & (commands.stamp_ns == data.joint_states.stamp_ns[k - 1])
    ]
    assert table["voltage"][k - 1] == np.clip(previous[0], -12.0, 12.0)
