"""The change policy refuses, during a run, what would stall lockstep (no ROS: the rules the
nodes' parameter callbacks and the in-process loop share; ``test_lockstep_refusals`` sends the
same changes to a running ROS run).

The run's command sources come from its own configuration: the loader gives the plant
``command_sources`` (the controllers, or the voltage source in open loop), and
``command_source`` must be one of them or empty.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from controllers.change_policy import GainChanges
from controllers.registry import make_law
from motor_sim.change_policy import APPLIED, rejected
from motor_sim.plant import PlantError
from motor_sim.plant_changes import FIXED_FOR_RUN, PlantChanges
from motor_sim.plant_settings import SETTINGS_BY_NAME, resolve_settings
from servo_sim.experiment import load_experiment
from servo_sim.experiment.located_yaml import ConfigError
from servo_sim.paths import config_dir
from servo_sim.sim.loop import simulate

EXPERIMENTS = config_dir() / "experiments"
MODELS = config_dir() / "models"
NOPE = (
    "command_source: 'nope' is not a command source of this run (pid_controller, "
    "smc_controller; empty takes any of them)"
)


def two_controllers(directory: Path, events: str = "") -> Path:
    path = directory / "two.yaml"
    path.write_text(
        f"""
name: two
model: {MODELS / "inertia.yaml"}
duration: 0.05
plant: {{period: 0.001}}
reference: {{quantity: theta, profile: {{type: constant, value: 0.5}}}}
controllers:
  - {{type: pid, gains: {{kp: 2.0}}}}
  - {{type: smc, gains: {{c: 5.0, k: 0.5}}}}
{events}
"""
    )
    return path


def test_the_loader_gives_the_plant_the_runs_command_sources(tmp_path: Path) -> None:
    closed = load_experiment(two_controllers(tmp_path))
    assert closed.plant_params["command_sources"] == "pid_controller,smc_controller"
    assert closed.plant_settings.command_source == "pid_controller"
    opened = load_experiment(EXPERIMENTS / "open_loop_step.yaml")
    assert opened.plant_params["command_sources"] == "voltage_source"
    assert opened.plant_settings.command_source == ""


def test_a_command_source_must_be_one_of_the_runs(tmp_path: Path) -> None:
    exp = load_experiment(two_controllers(tmp_path))
    changes = PlantChanges(exp.plant_params, exp.plant_settings)
    for bad in ("nope", "reference_generator", "voltage_source"):
        assert changes.set({"command_source": bad}).startswith(
            f"command_source: {bad!r} is not a command source of this run"
        )
    assert changes.set({"command_source": "nope"}) == NOPE
    assert changes.command_source == "pid_controller"
    for good in ("smc_controller", "", "pid_controller"):
        assert changes.set({"command_source": good}) == ""
        assert changes.command_source == good


def _another(value):
    """A different value of the same type."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value * 2 + 1
    return f"{value}x"


def test_every_setting_that_times_or_starts_a_run_is_fixed(tmp_path: Path) -> None:
    exp = load_experiment(two_controllers(tmp_path))
    values = exp.plant_settings.values
    for name in FIXED_FOR_RUN:
        changes = PlantChanges(exp.plant_params, exp.plant_settings)
        value = values[name]
        other = _another(value)
        assert changes.set({name: other}) == f"{name}: cannot change during a run", name
        assert changes.set({name: value}) == "", f"{name}: 'changed' to its value"
        assert changes.settings.values[name] == value
    assert {"period", "timing_mode", "substeps", "command_timeout", "duration"} <= set(
        FIXED_FOR_RUN
    )
    # What may still change: the drive's limits and the physics, and the command source.
    free = set(SETTINGS_BY_NAME) - set(FIXED_FOR_RUN)
    assert {"voltage_max", "saturation_enabled", "safe_state", "command_source"} <= free
    assert not {n for n in free if "timeout" in n or n.startswith(("wait_", "initial_"))}


def test_a_plant_without_its_sources_asks_who_publishes_commands() -> None:
    model = str(MODELS / "inertia.yaml")
    publishing = ["smc_controller"]
    changes = PlantChanges({"model_file": model}, running_sources=lambda: publishing)
    assert changes.set({"command_source": "nope"}) == (
        "command_source: 'nope' is not a command source of this run (smc_controller; "
        "empty takes any of them)"
    )
    assert changes.set({"command_source": "smc_controller"}) == ""
    publishing.clear()
    assert changes.set({"model.inertia": 2.0}) == ""  # an unchanged source is not asked about
    assert "(none seen; " in changes.set({"command_source": "pid_controller"})
    assert changes.set({"command_source": ""}) == ""
    # Without a view of the graph (a library user), any name is taken, as before.
    assert PlantChanges({"model_file": model}).set({"command_source": "x"}) == ""


def test_settings_refuse_a_start_with_a_source_not_among_the_runs() -> None:
    params = {"model_file": str(MODELS / "inertia.yaml"), "command_sources": "voltage_source"}
    with pytest.raises(PlantError, match=r"^command_source: 'pid' is not a command source"):
        resolve_settings({**params, "command_source": "pid"})
    assert resolve_settings({**params, "command_source": "voltage_source"}).command_source


def test_an_experiment_may_not_set_the_command_sources(tmp_path: Path) -> None:
    path = tmp_path / "sources.yaml"
    path.write_text(
        f"name: s\nmodel: {MODELS / 'inertia.yaml'}\nduration: 0.01\n"
        "plant: {command_sources: pid_controller}\n"
        "source: {voltage: {type: constant, value: 1.0}}\n"
    )
    with pytest.raises(ConfigError, match="command_sources: set by servo-sim"):
        load_experiment(path)
    path.write_text(
        f"name: s\nmodel: {MODELS / 'inertia.yaml'}\nduration: 0.01\n"
        "plant: {command_source: pid_controller}\n"
        "source: {voltage: {type: constant, value: 1.0}}\n"
    )
    with pytest.raises(ConfigError, match=r"'pid_controller' is not a command source of this run"):
        load_experiment(path)


def test_a_controllers_model_file_and_substeps_are_fixed() -> None:
    gains = {
        "model_file": str(MODELS / "pid_opamp.yaml"),
        "inputs": "error = tach_constant * omega_d - tach_voltage",
        "command": "u",
        "parameters": "k_i=100",
    }
    changes = GainChanges("bond_graph", make_law("bond_graph", gains), gains)
    assert changes.set({"substeps": 1e6}) == "substeps: cannot change during a run"
    assert changes.set({"substeps": 10.0}) == ""  # its value (the default)
    other = str(MODELS / "arsmc_controller.yaml")
    assert changes.set({"model_file": other}) == "model_file: cannot change during a run"
    assert changes.set({"parameters": "k_i=200"}) == ""
    assert changes.law.gains.substeps == 10.0
    pid = GainChanges("pid", make_law("pid", {"kp": 1.0}), {"kp": 1.0})
    assert pid.set({"kp": 2.0}) == ""


def test_an_event_naming_no_source_of_the_run_is_refused_in_process(tmp_path: Path) -> None:
    """It crashed the in-process loop (a KeyError on the unknown source's command column)
    and, through ROS, left every later step to wait out the command timeout."""
    events = (
        "events:\n"
        "  - {t: 0.01, kind: parameter, node: motor_sim, name: command_source, value: nope}\n"
        "  - {t: 0.02, kind: parameter, node: motor_sim, name: substeps, value: 100000}\n"
        "  - {t: 0.03, kind: swap, controller: smc_controller}\n"
    )
    exp = load_experiment(two_controllers(tmp_path, events))
    trace = simulate(exp)
    outcomes = [outcome for _, _, _, outcome in trace.events]
    assert outcomes == [
        rejected(NOPE),
        rejected("substeps: cannot change during a run"),
        APPLIED,
    ]
    assert trace.source[-1] == "smc_controller"
