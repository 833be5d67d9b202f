"""Node parameters: bad values at start-up end the node with exit code 2 and one line naming the
parameter; at runtime the set_parameters service rejects invalid changes with a reason and keeps
the old value, and accepts valid ones.

Nodes run as subprocesses in this test process's domain (``start_process``); the parameter
services are called from a node in a private rclpy Context (``rclpy_context``).
"""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
import yaml
from parameter_client import ParameterClient
from rclpy.parameter import Parameter

from controllers.change_policy import gain_reason
from controllers.registry import default_gains
from servo_sim.paths import config_dir

PYTHON = sys.executable
DC_MOTOR = str(config_dir() / "models" / "dc_motor.yaml")
CONTROLLER = "controllers.ros.controller_node"
PLANT = [PYTHON, "-m", "motor_sim.ros.plant_node", "--ros-args", "-p", f"model_file:={DC_MOTOR}"]

# parameter := value, and what stderr must name (the parameter, the value or the range)
BAD_PLANT_VALUES = {
    "model.armature_resistance:=0.0": ("model.armature_resistance", "0.0", "(0.0, 1000000.0]"),
    "model.rotor_inertia:=0.0": ("model.rotor_inertia", "0.0", "(0.0"),
    "model.gear_ratio:=-81.0": ("model.gear_ratio", "-81.0", "Min: 0.0"),
    "period:=0.0": ("period", "0.0", "Min: 1e-06"),
    "voltage_max:=0.0": ("voltage_max", "0.0", "(0.0, 1000000.0]"),
    "timing_mode:=fast": ("timing_mode", "'fast'", "['lockstep', 'realtime']"),
    "substeps:=0": ("substeps", "0", "Min: 1"),
    "realtime_priority:=100": ("realtime_priority", "100", "Max: 99"),
}


def _finish(proc: subprocess.Popen[str], timeout: float) -> tuple[int | None, str]:
    """Wait up to ``timeout`` s for ``proc``; its exit code (None if still running) and stderr."""
    try:
        _, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, ""
    return proc.returncode, stderr


@pytest.mark.parametrize("arg", list(BAD_PLANT_VALUES))
def test_bad_plant_values_are_user_errors_naming_the_parameter(rclpy_context, arg) -> None:
    """In-process, as rclpy's test_node does (the process-level exit 2 is tested below): the
    node refuses to start with an error ``run_node`` reports in one line."""
    from rclpy.exceptions import InvalidParameterValueException

    from motor_sim.errors import MotorSimError
    from motor_sim.ros.plant_node import MotorSimNode

    name, text = arg.split(":=")
    overrides = [
        Parameter("model_file", value=DC_MOTOR),
        Parameter(name, value=yaml.safe_load(text)),
    ]
    with pytest.raises((MotorSimError, InvalidParameterValueException)) as caught:
        MotorSimNode(context=rclpy_context, parameter_overrides=overrides).destroy_node()
    line = f"motor_sim: {caught.value}"
    assert len(line.splitlines()) == 1, line
    for wanted in BAD_PLANT_VALUES[arg]:
        assert wanted in line, f"{arg}: {wanted!r} not in {line!r}"


def test_plant_parameter_of_the_wrong_type_exits_2(start_process) -> None:
    """A value of the wrong type is a user error too: one line, exit 2, no traceback."""
    code, stderr = _finish(start_process([*PLANT, "-p", "period:=abc"]), timeout=30)
    assert "Traceback" not in stderr, stderr
    assert code == 2
    assert "period" in stderr and "abc" in stderr


def test_missing_model_file_exits_2(start_process, tmp_path) -> None:
    missing = tmp_path / "no_such_model.yaml"
    code, stderr = _finish(
        start_process(
            [PYTHON, "-m", "motor_sim.ros.plant_node", "--ros-args", "-p", f"model_file:={missing}"]
        ),
        timeout=30,
    )
    assert code == 2, stderr
    assert str(missing) in stderr and "Traceback" not in stderr


# law, parameter := value, what stderr must name
BAD_CONTROLLER_VALUES = (
    ("smc", "c:=-1.0", ("c", "-1.0")),
    ("pid", "feedback:=current", ("feedback", "current")),
    ("arsmc", "inertia_min:=2.0", ("inertia_min", "2.0")),  # > inertia_max (1.5): relational
    ("arsmc", "boundary_layer:=relay", ("boundary_layer", "relay")),
    ("pid", "derivative_filter_start:=warm", ("derivative_filter_start", "warm")),
)


def test_bad_controller_values_exit_2(start_process) -> None:
    procs = [
        (arg, named, start_process([PYTHON, "-m", CONTROLLER, kind, "--ros-args", "-p", arg]))
        for kind, arg, named in BAD_CONTROLLER_VALUES
    ]
    for arg, named, proc in procs:
        code, stderr = _finish(proc, timeout=30)
        assert code == 2, f"{arg}: exit code {code}, stderr {stderr!r}"
        assert "Traceback" not in stderr
        for text in named:
            assert text in stderr, f"{arg}: {text!r} not in {stderr!r}"


# -- runtime changes through the parameter services ------------------------------------------------


@pytest.fixture
def parameter_client(rclpy_context):
    made: list[ParameterClient] = []

    def connect(node_name: str) -> ParameterClient:
        client = ParameterClient(rclpy_context, node_name)
        made.append(client)
        return client

    yield connect
    for client in made:
        client.close()


def test_controller_gains_at_runtime(start_process, parameter_client) -> None:
    proc = start_process(
        [
            PYTHON,
            "-m",
            CONTROLLER,
            "smc",
            "--ros-args",
            "-p",
            "c:=0.5",
            "-p",
            "u_min:=-5.0",
            "-p",
            "u_max:=5.0",
        ]
    )
    client = parameter_client("smc_controller")
    assert proc.poll() is None

    # The node's refusals are the controllers' one check, word for word (the lab's and the
    # in-process loop's, controllers.change_policy.gain_reason).
    gains = {**default_gains("smc"), "c": 0.5, "u_min": -5.0, "u_max": 5.0}
    ok, reason = client.set("c", -1.0)  # outside the declared range: rclpy's descriptor check
    assert not ok
    assert "Parameter c out of range" in reason and "-1.0" in reason, reason
    assert reason == gain_reason("smc", gains, {"c": -1.0})
    assert client.get("c") == 0.5

    ok, reason = client.set("c", 0.0)  # inside the range, but the law wants c > 0
    assert not ok
    assert reason == "SmcGains.c = 0.0: must be > 0", reason
    assert reason == gain_reason("smc", gains, {"c": 0.0})
    assert client.get("c") == 0.5

    ok, reason = client.set("u_min", 6.0)  # u_min >= u_max: the law's relational check
    assert not ok
    assert "u_min = 6.0" in reason and "u_max = 5.0" in reason, reason
    assert reason == gain_reason("smc", gains, {"u_min": 6.0})
    assert client.get("u_min") == -5.0

    ok, reason = client.set("k", math.nan)
    assert not ok and "k" in reason, reason

    ok, reason = client.set("signals", ["error"])
    assert not ok and "signals" in reason and "read-only" in reason, reason

    # The boundary layer sat(s/phi): a declared gain of the same law class, with its range.
    ok, reason = client.set("boundary_layer", "relay")
    assert not ok and "boundary_layer" in reason and "sat" in reason, reason
    ok, reason = client.set("boundary_width", -0.5)
    assert not ok and "boundary_width out of range" in reason, reason
    ok, reason = client.set_atomically(boundary_layer="sat", boundary_width=0.5)
    assert ok, reason
    assert client.get("boundary_layer") == "sat"

    ok, reason = client.set("c", 2.0)
    assert ok, reason
    assert client.get("c") == 2.0

    # both bounds at once: valid together, though u_min = 6 alone is not
    ok, reason = client.set_atomically(u_min=6.0, u_max=7.0)
    assert ok, reason
    assert (client.get("u_min"), client.get("u_max")) == (6.0, 7.0)
    assert proc.poll() is None


def test_plant_parameters_at_runtime(start_process, parameter_client) -> None:
    # Lockstep with nobody driving it: the plant waits for a command of step 0 and serves its
    # parameter services meanwhile, with no 1 kHz loop competing for the CPU.
    proc = start_process([*PLANT, "-p", "wait_for_subscribers:=0", "-p", "duration:=0.0"])
    client = parameter_client("motor_sim")
    assert proc.poll() is None

    for name, value in (
        ("period", 0.002),
        ("timing_mode", "realtime"),
        ("model_file", DC_MOTOR + "x"),
        ("substeps", 100000),
        ("command_timeout", 3600.0),
        ("duration", 5.0),
        ("initial_position", 1.0),
    ):
        ok, reason = client.set(name, value)
        assert not ok, name
        assert reason == f"{name}: cannot change during a run", reason
    assert client.get("period") == 0.001
    assert client.get("substeps") == 10

    ok, reason = client.set("model.armature_resistance", 0.0)  # inside the declared range [0, 1e6]
    assert not ok
    assert "model.armature_resistance" in reason, reason
    assert client.get("model.armature_resistance") == 3.13

    ok, reason = client.set("model.load_inertia", 1e-4)
    assert ok, reason
    assert client.get("model.load_inertia") == 1e-4
    assert proc.poll() is None


def test_a_plant_started_by_hand_takes_a_command_source_that_publishes(
    start_process, parameter_client, wait_until
) -> None:
    """Without ``command_sources`` (a servo-sim run always gives them) the plant takes as a
    command source only a node that publishes /motor/voltage_command now."""
    proc = start_process([*PLANT, "-p", "wait_for_subscribers:=0", "-p", "duration:=0.0"])
    client = parameter_client("motor_sim")
    ok, reason = client.set("command_source", "smc_controller")
    assert not ok
    assert reason == (
        "command_source: 'smc_controller' is not a command source of this run (none seen; "
        "empty takes any of them)"
    ), reason
    assert client.get("command_source") == ""

    start_process([PYTHON, "-m", CONTROLLER, "smc"])
    wait_until(
        lambda: client.set("command_source", "smc_controller")[0],
        timeout=30,
        what="the plant to see smc_controller publishing commands",
    )
    assert client.get("command_source") == "smc_controller"
    ok, reason = client.set("command_source", "nope")
    assert not ok and reason.startswith("command_source: 'nope' is not a command source"), reason
    assert "(smc_controller; " in reason, reason
    assert client.set("command_source", "") == (True, "")
    assert proc.poll() is None


def test_a_plant_given_its_command_sources_takes_only_those(
    start_process, parameter_client
) -> None:
    sources = "command_sources:=pid_controller,smc_controller"
    proc = start_process([*PLANT, "-p", "wait_for_subscribers:=0", "-p", sources])
    client = parameter_client("motor_sim")
    assert client.set("command_source", "smc_controller") == (True, "")
    ok, reason = client.set("command_source", "arsmc_controller")
    assert not ok
    assert reason == (
        "command_source: 'arsmc_controller' is not a command source of this run "
        "(pid_controller, smc_controller; empty takes any of them)"
    ), reason
    ok, reason = client.set("command_sources", "arsmc_controller")
    assert (ok, reason) == (False, "command_sources: cannot change during a run")
    assert client.get("command_source") == "smc_controller"
    assert proc.poll() is None


def test_a_plant_refuses_to_start_with_a_command_source_not_among_its_sources(
    start_process,
) -> None:
    code, stderr = _finish(
        start_process(
            [*PLANT, "-p", "command_sources:=voltage_source", "-p", "command_source:=pid"]
        ),
        timeout=30,
    )
    assert code == 2, stderr
    assert "command_source: 'pid' is not a command source of this run (voltage_source" in stderr
    assert "Traceback" not in stderr
