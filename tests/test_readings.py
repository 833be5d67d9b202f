"""The readings table of REPORT.md: each reading's plant, measured two independent ways."""

from __future__ import annotations

import pytest

from servo_sim.analysis import pid_sampling
from servo_sim.analysis.readings import FIG10_KI, all_readings, report_rows
from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir


@pytest.fixture(scope="module")
def readings():
    return {r.name: r for r in all_readings(duration=0.5)}


def test_each_reading_has_its_open_loop_numbers(readings) -> None:
    assert list(readings) == [
        "motor_sim",
        "motor_sim.yaml, B_m = 0",
        "motor_sim_paper_literal",
        "motor_sim_double_damping",
    ]
    default, literal = readings["motor_sim"], readings["motor_sim_paper_literal"]
    double = readings["motor_sim_double_damping"]
    assert 0.70 <= default.dc_gain <= 0.75 and 13.5e-3 <= default.slow_time_constant <= 15.5e-3
    assert literal.dc_gain == pytest.approx(0.738, rel=0.01)
    assert literal.slow_time_constant == pytest.approx(14.7e-3, rel=0.02)
    assert double.dc_gain == pytest.approx(0.368, rel=0.01)  # the back-EMF damping twice
    assert len(report_rows(list(readings.values()))) == 4


def test_fig10_overshoots_equal_the_hand_written_odes_loop(readings) -> None:
    # The table's overshoots come from the bond graph's transfer function; pid_sampling's from
    # the hand-written motor ODE: two derivations, one number.
    values = load_experiments(config_dir() / "experiments" / "open_loop_step.yaml")[0]
    values = values.plant_settings.model_values
    for ki, got in zip(FIG10_KI, readings["motor_sim"].fig10_overshoot, strict=True):
        assert got == pytest.approx(pid_sampling.continuous_overshoot(values, ki), abs=0.02)
