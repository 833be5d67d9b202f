"""``servo_sim.simulate``: the code of docs/python_api.md runs as written, and its response is
``servo-sim export``'s table of the same run written as an experiment file, bit for bit; a law
object, an experiment entry and a kind with gains are one and the same run.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers.custom import load_law
from controllers.pid import Pid, PidGains
from servo_sim import cli, plant, simulate
from servo_sim.analysis.export import build_table
from servo_sim.experiment.located_yaml import ConfigError
from servo_sim.recording.bag_reader import read_bag

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "python_api.md"
EXAMPLE = ROOT / "examples" / "custom_controller"
MOTOR = ROOT / "config" / "motor_sim.yaml"


def _code_blocks(path: Path) -> list[str]:
    """The ```python blocks of a Markdown file, in order."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), flags=re.S | re.M)


def _columns(response) -> dict[str, np.ndarray]:
    """A response's time, inputs and outputs by label."""
    out = {"t": np.asarray(response.time)}
    out.update(zip(response.input_labels, np.asarray(response.inputs), strict=True))
    out.update(zip(response.output_labels, np.asarray(response.outputs), strict=True))
    return out


def _assert_table_equals(response, table: dict[str, np.ndarray]) -> None:
    columns = _columns(response)
    numeric = [c for c in table if table[c].dtype != object]
    assert sorted(columns) == sorted(numeric)
    for name in numeric:
        assert np.array_equal(columns[name], table[name], equal_nan=True), name


@pytest.fixture(scope="module")
def documented(tmp_path_factory) -> dict:
    """The namespace the page's code blocks leave, run from the repository's root."""
    blocks = _code_blocks(DOC)
    assert len(blocks) == 2
    namespace: dict = {"__name__": "docs_python_api"}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        for i, block in enumerate(blocks):
            exec(compile(block, f"{DOC}[block {i}]", "exec"), namespace)
    return namespace


def test_the_documented_example_is_the_example_experiment_bit_for_bit(documented, tmp_path):
    out = tmp_path / "run"
    example = EXAMPLE / "experiment.yaml"
    assert cli.main(["run", str(example), "--in-process", "--no-progress", "--out", str(out)]) == 0
    response = documented["response"]
    assert response.title == "custom_state_feedback" and len(response.time) == 501
    _assert_table_equals(response, build_table(read_bag(out / "bag")))
    assert response.input_labels == ["load_torque", "theta_ref", "omega_ref", "accel_ref"]
    assert response.output_labels[:6] == [
        "theta", "omega", "current", "tach_voltage", "voltage", "voltage_command",
    ]  # fmt: skip


def test_the_documented_example_prints_what_the_page_says(tmp_path) -> None:
    """Run as a user would, in a fresh interpreter: no traceback, the two printed lines."""
    code = "\n".join(_code_blocks(DOC))
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    assert lines[0].startswith("{'RiseTime': ") and "'Overshoot': " in lines[0]
    assert re.fullmatch(r"peak speed \d+\.\d\d rad/s", lines[1]), lines


def test_a_law_object_and_its_entry_are_the_same_run(documented) -> None:
    np.testing.assert_array_equal(documented["by_object"].outputs, documented["by_entry"].outputs)
    motor = plant(parameters=MOTOR)
    law_cls = load_law("state_feedback:StateFeedback", str(EXAMPLE))
    by_object = simulate(motor, law_cls(law_cls.GAINS(k_i=300.0)), 0.5, 0.1)
    entry = {"type": "custom", "law": "state_feedback:StateFeedback", "path": str(EXAMPLE),
             "gains": {"k_i": 300.0}}  # fmt: skip
    assert np.array_equal(by_object.outputs, simulate(motor, entry, 0.5, 0.1).outputs,
                          equal_nan=True)  # fmt: skip


def test_a_pid_object_equals_its_experiment_file(tmp_path) -> None:
    """The kind-and-gains route and the object route agree with a file run through the CLI."""
    gains = {"kp": 60.0, "ki": 20.0, "kd": 0.5, "derivative_time_constant": 0.005,
             "feedback": "theta", "u_min": -12.0, "u_max": 12.0}  # fmt: skip
    file = tmp_path / "pid.yaml"
    file.write_text(
        f"parameters: {MOTOR}\nduration: 0.2\n"
        "reference: {quantity: theta, profile: {type: sine, amplitude: 0.5, frequency: 2.0}}\n"
        f"controllers: [{{type: pid, gains: {gains}}}]\n".replace("'", "")
    )
    out = tmp_path / "run"
    assert cli.main(["run", str(file), "--in-process", "--no-progress", "--out", str(out)]) == 0
    sine = {"type": "sine", "amplitude": 0.5, "frequency": 2.0}
    response = simulate(plant(parameters=MOTOR), Pid(PidGains(**gains)), sine, 0.2)
    _assert_table_equals(response, build_table(read_bag(out / "bag")))


def test_open_loop_takes_the_voltage_as_its_input() -> None:
    response = simulate(plant(parameters=MOTOR), None, 6.0, 0.05)
    columns = _columns(response)
    assert response.input_labels == ["voltage_command"]
    assert (columns["voltage_command"] == 6.0).all() and columns["omega"][-1] > 1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"controller": {"type": "pid", "gains": {"kp": -1.0}}},
         "simulate(): controllers[0].gains: PidGains.kp = -1.0: must be >= 0"),
        ({"controller": {"type": "custom", "law": "state_feedback:StateFeedback",
                         "path": str(EXAMPLE), "gains": {"u_max": 0.0}}},
         "simulate(): controllers[0].gains: StateFeedbackGains.u_max = 0.0: must be > 0"),
        ({"duration": -1.0}, "simulate(): duration: expected a number of seconds > 0"),
        ({"events": [{"t": 0.01, "kind": "swap", "controller": "smc_controller"}]},
         "simulate(): events[0].controller: 'smc_controller' is not a controller of this run"),
    ],
)  # fmt: skip
def test_a_bad_argument_is_named_as_its_experiment_key(kwargs, message) -> None:
    args = {"controller": {"type": "pid"}, "duration": 0.01, **kwargs}
    with pytest.raises(ConfigError) as caught:
        simulate(plant(parameters=MOTOR), args.pop("controller"), 1.0, args.pop("duration"),
                 **args)  # fmt: skip
    assert str(caught.value).startswith(message), str(caught.value)


def test_importing_servo_sim_does_not_import_the_api() -> None:
    """``servo_sim.simulate`` is imported on first use, so the CLI's start stays light."""
    code = "import sys, servo_sim; print('servo_sim.api' in sys.modules, servo_sim.simulate)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)  # fmt: skip
    assert done.stdout.startswith("False <function simulate at ")
