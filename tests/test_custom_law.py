"""A user's own law (``type: custom``): loaded from its module at load time, refused in one line
(exit 2) when it cannot be, its gains declared as ROS parameters with the texts and ranges of
its Gains fields, and checked by the same rules in-process and in the node.
"""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter

from controllers import custom
from controllers.change_policy import gain_reason
from controllers.registry import default_gains, default_signals
from servo_sim import cli, simulate
from servo_sim.api import plant
from servo_sim.experiment import load_experiment
from servo_sim.paths import config_dir

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_controller"
MOTOR = str(config_dir() / "motor_sim.yaml")
IDENTITY = {custom.LAW: "state_feedback:StateFeedback", custom.LAW_PATH: str(EXAMPLE)}

LAW_MODULE = """
from dataclasses import dataclass

from controllers.base import ControlLaw, Gains
from controllers.custom import gain


@dataclass(frozen=True)
class HoldGains(Gains):
    level: float = gain(1.0, "Output level, V.", -10.0, 10.0)


class Hold(ControlLaw[HoldGains]):
    SIGNALS = ()
    GAINS = HoldGains

    def _reset_state(self):
        pass

    def _inputs(self, measurement, reference):
        return (measurement.theta,)

    def _step(self, dt, measurement, reference):
        return self.gains.level, ()


class NotALaw:
    pass


class Abstract(ControlLaw[HoldGains]):
    GAINS = HoldGains


@dataclass(frozen=True)
class NoneGains(Gains):
    tau: float | None = None


class NoneDefault(Hold):
    GAINS = NoneGains


@dataclass(frozen=True)
class ReservedGains(Gains):
    signals: str = "x"


class Reserved(Hold):
    GAINS = ReservedGains
"""

# law, path, gains, (the key the line names, what it must say)
BAD_LAWS = {
    "no_module": ("absent_module:Hold", ".", {}, ("law", "no module 'absent_module'")),
    "no_class": ("{module}:Missing", ".", {}, ("law", "has no 'Missing'")),
    "not_a_law": ("{module}:NotALaw", ".", {}, ("law", "not a subclass of controllers.base")),
    "abstract": ("{module}:Abstract", ".", {}, ("law", "abstract methods not implemented: _")),
    "none_default": ("{module}:NoneDefault", ".", {}, ("law", "gain 'tau': needs a default")),
    "reserved_name": ("{module}:Reserved", ".", {}, ("law", "the node's own parameter")),
    "not_a_reference": ("{module}.Hold", ".", {}, ("law", "expected 'module:ClassName'")),
    "path_not_a_directory": ("{module}:Hold", "nowhere", {}, ("law", "is not a directory")),
    "shadowed_module": ("json:Hold", ".", {}, ("law", "not in")),
    "out_of_range": ("{module}:Hold", ".", {"level": 11.0}, ("gains", "out of range Min: -10")),
    "unknown_gain": ("{module}:Hold", ".", {"kp": 1.0}, ("gains.kp", "unknown gain for custom")),
    "identity_as_gain": ("{module}:Hold", ".", {"law": "x:Y"}, ("gains.law", "not a gain")),
}


def _experiment(directory: Path, law: str, path: str, gains: dict, name: str) -> Path:
    data = {
        "parameters": MOTOR,
        "duration": 0.01,
        "reference": {"profile": {"type": "constant", "value": 1.0}},
        "controllers": [{"type": "custom", "law": law, "path": path, "gains": gains}],
    }
    file = directory / f"{name}.yaml"
    file.write_text(yaml.safe_dump(data, sort_keys=False))
    return file


@pytest.mark.parametrize("case", list(BAD_LAWS))
def test_a_law_that_cannot_be_loaded_is_one_line_and_exit_2(tmp_path, capsys, case) -> None:
    module = f"user_law_{case}"  # one module per case: sys.modules keeps what was imported
    (tmp_path / f"{module}.py").write_text(LAW_MODULE)
    (tmp_path / "json.py").write_text(LAW_MODULE)  # a module named like the standard library's
    law, path, gains, (key, message) = BAD_LAWS[case]
    file = _experiment(tmp_path, law.format(module=module), path, gains, case)
    out = tmp_path / "out"
    assert cli.main(["run", str(file), "--out", str(out), "--in-process", "--no-progress"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"servo-sim run: {file}:"), lines[0]
    assert f": controllers[0].{key}: " in lines[0], lines[0]
    assert message in lines[0], lines[0]
    assert not out.exists()


def test_law_and_path_belong_to_custom_controllers_only(tmp_path, capsys) -> None:
    file = _experiment(tmp_path, "x:Y", ".", {}, "pid_with_law")
    data = yaml.safe_load(file.read_text())
    data["controllers"][0]["type"] = "pid"
    file.write_text(yaml.safe_dump(data))
    assert cli.main(["run", str(file), "--out", str(tmp_path / "o"), "--in-process"]) == 2
    assert "controllers[0].law: only for type custom" in capsys.readouterr().err


def test_the_example_loads_with_its_path_relative_to_the_file() -> None:
    exp = load_experiment(EXAMPLE / "experiment.yaml")
    (spec,) = exp.controllers
    assert spec.node == "custom_controller"
    assert spec.gains == {**IDENTITY, "k_theta": 54.0, "k_omega": 0.4, "k_i": 540.0, "u_max": 12.0}
    # published as the built-in laws' names where it has them, its own name else
    assert default_signals("custom", spec.gains) == {
        "e": "error", "e_dot": "error_rate", "i": "i_term", "u_unsat": "command_unsaturated",
    }  # fmt: skip


def test_gains_are_declared_parameters_with_the_fields_texts_and_ranges(rclpy_context) -> None:
    """The node (in this process, a private Context, as rclpy's own tests do) declares every
    gain with its field's description and range; a change out of range is refused with the
    words the in-process run uses; the law's identity is fixed for the run."""
    from controllers.ros.controller_node import ControllerNode

    overrides = [Parameter(k, value=v) for k, v in IDENTITY.items()]
    overrides.append(Parameter("k_i", value=600.0))
    node = ControllerNode("custom", context=rclpy_context, parameter_overrides=overrides)
    try:
        assert node.get_name() == "custom_controller"
        assert type(node.law).__name__ == "StateFeedback" and node.law.gains.k_i == 600.0
        names = ["k_theta", "k_omega", "k_i", "u_max", "law", "law_path"]
        described = dict(zip(names, node.describe_parameters(names), strict=True))
        k_theta = described["k_theta"]
        assert k_theta.description == "Angle error gain, V/rad."
        ((span,),) = [k_theta.floating_point_range]
        assert (span.from_value, span.to_value, span.step) == (0.0, 1e4, 0.0)
        assert described["u_max"].floating_point_range[0].to_value == 1e3
        assert "module:ClassName" in described["law"].description
        gains = node.changes.gains
        for name, value in (("k_theta", -1.0), ("k_theta", 2e4), ("u_max", 0.0), ("law", "a:B")):
            (result,) = node.set_parameters([Parameter(name, value=value)])
            assert not result.successful, (name, value)
            in_process = gain_reason("custom", gains, {name: value})
            if name == "law":
                assert result.reason == "law: cannot change during a run"
            elif name == "u_max":  # inside the range, refused by validate()
                assert result.reason == in_process == "StateFeedbackGains.u_max = 0.0: must be > 0"
            else:  # rclpy's range check, before the callback: the same words in-process
                assert in_process in result.reason, (result.reason, in_process)
        (result,) = node.set_parameters([Parameter("k_i", value=900.0)])
        assert result.successful and node.law.gains.k_i == 900.0
    finally:
        node.destroy_node()


def test_a_node_started_with_an_unloadable_law_exits_2_with_one_line(start_process) -> None:
    node = [sys.executable, "-m", "controllers.ros.controller_node", "custom"]
    proc = start_process([*node, "--ros-args", "-p", "law:=state_feedback:Missing",
                          "-p", f"law_path:={EXAMPLE}"])  # fmt: skip
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2, stderr
    assert stderr.splitlines() == [
        "custom_controller: law 'state_feedback:Missing': module 'state_feedback' has no 'Missing'"
    ]


def test_default_gains_name_the_law_and_its_directory() -> None:
    assert default_gains("custom", IDENTITY) == {
        **IDENTITY, "k_theta": 54.0, "k_omega": 0.4, "k_i": 540.0, "u_max": 12.0,
    }  # fmt: skip


TACH_LAW = textwrap.dedent(
    """
    from dataclasses import dataclass

    from controllers.base import ControlLaw, Gains


    @dataclass(frozen=True)
    class TachGains(Gains):
        k: float = 2.0


    class TachSpeed(ControlLaw[TachGains]):
        '''u = k (omega_d - tach_voltage): a speed loop on the tachogenerator (1 V s/rad).'''

        SIGNALS = ("e",)
        GAINS = TachGains

        def _reset_state(self):
            pass

        def _inputs(self, measurement, reference):
            return reference.omega, measurement.tach_voltage

        def _step(self, dt, measurement, reference):
            e = reference.omega - measurement.tach_voltage
            return self.gains.k * e, (e,)
    """
)


def test_the_in_process_loop_gives_every_law_the_tach_voltage(tmp_path) -> None:
    """The node hands a law the tach voltage of /motor/state whenever the model has one; the
    in-process loop must too (it did only for a PID on feedback tach_voltage)."""
    (tmp_path / "tach_law.py").write_text(TACH_LAW)
    law = {"type": "custom", "law": "tach_law:TachSpeed", "path": str(tmp_path)}
    response = simulate(plant(parameters=MOTOR), law, 2.0, 0.05, quantity="omega")
    out = dict(zip(response.output_labels, response.outputs, strict=True))
    assert np.isfinite(out["voltage_command"]).all()
    np.testing.assert_array_equal(out["voltage_command"], 2.0 * (2.0 - out["tach_voltage"]))
    np.testing.assert_array_equal(out["error"], 2.0 - out["tach_voltage"])
