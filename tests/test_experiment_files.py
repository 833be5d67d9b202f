"""Malformed experiment files: a ConfigError naming the file, the key path and its line, and
through ``servo-sim run`` exit code 2 with that one line on stderr (no traceback, no output)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from servo_sim import cli
from servo_sim.experiment import load_experiments
from servo_sim.experiment.located_yaml import ConfigError
from servo_sim.paths import config_dir

CONFIG = config_dir()
SERVO_SIM = str(Path(sys.executable).parent / "servo-sim")

# A valid closed-loop experiment; each case replaces one ``{slot}`` line with a bad one.
TEMPLATE = """\
name: broken
{top}
parameters: {params}
duration: {duration}
plant:
  period: 0.001
  {plant}
reference:
  quantity: omega
  profile: {{type: {profile}, final: 1.0}}
controllers:
  - type: {kind}
    gains:
      {gains}
{sweep}
"""
DEFAULTS = {
    "top": "",
    "params": str(CONFIG / "motor_sim.yaml"),
    "duration": "0.05",
    "plant": "substeps: 10",
    "profile": "step",
    "kind": "pid",
    "gains": "kp: 1.0",
    "sweep": "",
}

# case -> (slots to change, marker on the reported line, key path, message fragment)
CASES = {
    "unknown_top_level_key": (
        {"top": "durration: 1.0"},
        "durration:",
        "durration",
        "unknown key (allowed: name, description, model, parameters",
    ),
    "negative_duration": (
        {"duration": "-1"},
        "duration:",
        "duration",
        "expected a number of seconds > 0, got -1",
    ),
    "duration_not_a_number": (
        {"duration": "fast"},
        "duration:",
        "duration",
        "expected a number of seconds > 0, got 'fast'",
    ),
    "unknown_controller_type": (
        {"kind": "lqr"},
        "- type: lqr",
        "controllers[0].type",
        "expected one of ['arsmc', 'bond_graph', 'custom', 'lti', 'pid', 'smc'], got 'lqr'",
    ),
    "unknown_gain": (
        {"gains": "kq: 1.0"},
        "kq:",
        "controllers[0].gains.kq",
        "unknown gain for pid (known: antiwindup,",
    ),
    "invalid_gain": (
        {"kind": "smc", "gains": "c: -1"},
        "gains:",
        "controllers[0].gains",
        "SmcGains.c = -1.0: must be > 0",  # the law's own message
    ),
    "bad_profile_type": (
        {"profile": "triangle"},
        "profile:",
        "reference.profile.type",
        "expected one of ['constant', 'ramp', 'sine', 'step'], got 'triangle'",
    ),
    "model_file_missing": (
        {"top": "model: {missing}"},
        "model:",
        "model",
        "cannot read {missing} (No such file or directory)",
    ),
    "plant_parameter_out_of_range": (
        {"plant": "model: {{armature_resistance: 0}}"},
        "model: {armature_resistance",
        "plant.model.armature_resistance",
        "0.0 ohm is outside (0.0, 1000000.0]",
    ),
    "unknown_plant_parameter": (
        {"plant": "perod: 0.002"},
        "perod:",
        "plant.perod",
        "unknown plant parameter",
    ),
    "sweep_key_cannot_be_set": (
        {"sweep": "sweep: {{controllers.3.gains.ki: [1.0, 2.0]}}"},
        "sweep:",
        "sweep.controllers.3.gains.ki",
        "cannot set this key (list index out of range)",
    ),
    "sweep_without_values": (
        {"sweep": "sweep: {{controllers.0.gains.ki: []}}"},
        "sweep:",
        "sweep.controllers.0.gains.ki",
        "expected a non-empty list of values",
    ),
}


def write_case(directory: Path, case: str) -> tuple[Path, int, str, str]:
    """Write the file of ``case``; (path, expected line, key, message fragment)."""
    slots, marker, key, message = CASES[case]
    missing = directory / "no_such_model.yaml"
    values = {**DEFAULTS, **{k: v.format(missing=missing) for k, v in slots.items()}}
    text = TEMPLATE.format(**values)
    lines = [n for n, line in enumerate(text.splitlines(), start=1) if marker in line]
    assert len(lines) == 1, f"{case}: marker {marker!r} on lines {lines}"
    path = directory / f"{case}.yaml"
    path.write_text(text)
    return path, lines[0], key, message.format(missing=missing)


def test_template_itself_is_valid(tmp_path: Path) -> None:
    """Without a bad slot the file loads, so each case fails for its own reason only."""
    path = tmp_path / "valid.yaml"
    path.write_text(TEMPLATE.format(**DEFAULTS))
    (exp,) = load_experiments(path)
    assert exp.controllers[0].kind == "pid" and exp.duration == 0.05


@pytest.mark.parametrize("case", list(CASES))
def test_config_error_names_file_key_and_line(tmp_path: Path, case: str) -> None:
    path, line, key, message = write_case(tmp_path, case)
    with pytest.raises(ConfigError) as info:
        load_experiments(path)
    err = info.value
    assert (err.path, err.key, err.line) == (str(path), key, line)
    assert str(err).startswith(f"{path}:{line}: {key}: ")
    assert message in str(err)
    assert "\n" not in str(err)


@pytest.mark.parametrize("case", list(CASES))
def test_servo_sim_run_exits_2_with_one_line(tmp_path: Path, capsys, case: str) -> None:
    path, line, key, message = write_case(tmp_path, case)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--in-process", "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"servo-sim run: {path}:{line}: {key}: ")
    assert message in captured.err
    assert not out.exists()  # nothing written for a file that does not load


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "syntax.yaml"
    path.write_text("name: t\nduration: [0.1\nplant: {}\n")
    with pytest.raises(ConfigError) as info:
        load_experiments(path)
    assert info.value.line == 3
    assert str(info.value).startswith(f"{path}:3: not valid YAML")


def test_missing_experiment_file(tmp_path: Path, capsys) -> None:
    path = tmp_path / "absent.yaml"
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--in-process"]) == 2
    err = capsys.readouterr().err
    assert err == f"servo-sim run: {path}: cannot read file (No such file or directory)\n"


@pytest.mark.ros
def test_real_processes_print_no_traceback(tmp_path: Path) -> None:
    """The installed ``servo-sim`` (a fresh interpreter each) for a few cases, side by side."""
    cases = ["unknown_top_level_key", "invalid_gain", "plant_parameter_out_of_range"]
    procs = {}
    for case in cases:
        path, line, key, _ = write_case(tmp_path, case)
        procs[case] = (
            path,
            line,
            key,
            subprocess.Popen(
                [SERVO_SIM, "run", str(path), "--out", str(tmp_path / case), "--no-progress"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            ),
        )
    for case, (path, line, key, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 2, (case, stderr)
        assert "Traceback" not in stderr
        assert len(stderr.splitlines()) == 1, stderr
        assert stderr.startswith(f"servo-sim run: {path}:{line}: {key}: "), stderr
        assert stdout == ""
