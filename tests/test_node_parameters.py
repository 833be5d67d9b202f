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
import rclpy
import yaml
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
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


class ParameterClient:
    """set/get/set-atomically on one node's parameter services, from a private Context."""

    def __init__(self, context, node_name: str) -> None:
        self.node = rclpy.create_node("parameter_test_client", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.clients = {
            "set": self.node.create_client(SetParameters, f"/{node_name}/set_parameters"),
            "get": self.node.create_client(GetParameters, f"/{node_name}/get_parameters"),
            "atomic": self.node.create_client(
                SetParametersAtomically, f"/{node_name}/set_parameters_atomically"
            ),
        }
        for name, client in self.clients.items():
            if not client.wait_for_service(timeout_sec=20.0):
                pytest.fail(f"{node_name}: {name} parameter service not available within 20 s")

    def _call(self, which: str, request):
        # A response sent before the server matched this client's response reader is lost
        # (volatile), which happens when discovery is slow on a loaded machine: ask again.
        # Every request here is idempotent.
        for _ in range(3):
            future = self.clients[which].call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=10.0)
            if future.done():
                return future.result()
            self.clients[which].remove_pending_request(future)
        pytest.fail(f"no answer to {which} in 3 tries of 10 s")

    def set(self, name: str, value) -> tuple[bool, str]:
        """Set one parameter; (successful, reason)."""
        msg = Parameter(name, value=value).to_parameter_msg()
        (result,) = self._call("set", SetParameters.Request(parameters=[msg])).results
        return result.successful, result.reason

    def set_atomically(self, **values) -> tuple[bool, str]:
        msgs = [Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
        result = self._call("atomic", SetParametersAtomically.Request(parameters=msgs)).result
        return result.successful, result.reason

    def get(self, name: str):
        (value,) = self._call("get", GetParameters.Request(names=[name])).values
        if value.type == ParameterType.PARAMETER_DOUBLE:
            return value.double_value
        if value.type == ParameterType.PARAMETER_STRING:
            return value.string_value
        if value.type == ParameterType.PARAMETER_INTEGER:
            return value.integer_value
        raise AssertionError(f"{name}: unexpected parameter type {value.type}")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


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
    ):
        ok, reason = client.set(name, value)
        assert not ok, name
        assert reason == f"{name}: cannot change during a run", reason
    assert client.get("period") == 0.001

    ok, reason = client.set("model.armature_resistance", 0.0)  # inside the declared range [0, 1e6]
    assert not ok
    assert "model.armature_resistance" in reason, reason
    assert client.get("model.armature_resistance") == 3.13

    ok, reason = client.set("model.load_inertia", 1e-4)
    assert ok, reason
    assert client.get("model.load_inertia") == 1e-4

    ok, reason = client.set("command_source", "smc_controller")
    assert ok, reason
    assert client.get("command_source") == "smc_controller"
    assert proc.poll() is None
