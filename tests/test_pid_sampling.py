"""Fig 10's sampling study: the numpy loop reproduces both shipped PID nodes' runs, the paper's
setting reproduces the continuous loop, and the claims of Fig 10 fail where they are false."""

from __future__ import annotations

import numpy as np
import pytest

from servo_sim.analysis import claims
from servo_sim.analysis import pid_sampling as ps
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.loop import simulate
from servo_sim.tools.digital_study import run_info, trace_table
from servo_sim.tools.reproduce_bond_graph import SAME_RESULT_TOLERANCE

EXPERIMENTS = config_dir() / "experiments"
KI = [100.0, 200.0, 400.0, 800.0]


def _omega(file: str, overrides: dict) -> tuple[np.ndarray, dict[str, float]]:
    exp = load_experiments(EXPERIMENTS / file, {"sweep": None, **overrides})[0]
    return np.asarray(simulate(exp).plant["omega"]), exp.plant_settings.model_values


def _overshoots(file: str) -> list[float]:
    out = []
    for exp in load_experiments(EXPERIMENTS / file):
        table = trace_table(simulate(exp), exp.controllers[0].node)
        out.append(compute_metrics(table, run_info(exp))["overshoot"] or 0.0)
    return out


@pytest.mark.parametrize("ki", [100.0, 800.0])
def test_the_numpy_loop_reproduces_both_shipped_pid_nodes(ki: float) -> None:
    block, values = _omega("pid_speed_ki_sweep.yaml", {"controllers.0.gains.ki": ki})
    node, _ = _omega("pid_speed_bond_graph.yaml", {"controllers.0.gains.parameters": f"k_i={ki:g}"})
    np.testing.assert_allclose(ps.step_response(values, ki, 1e-3, ps.Rules(*ps.BLOCK)), block,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(ps.step_response(values, ki, 1e-3, ps.Rules(*ps.OPAMP_NODE)),
                               node, rtol=0, atol=1e-12)


def test_paper_setting_reproduces_the_continuous_loop_and_1khz_does_not() -> None:
    values = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep_paper.yaml")[0]
    continuous = [ps.continuous_overshoot(values.plant_settings.model_values, k) for k in KI]
    paper = claims.overshoot_matches_continuous(KI, _overshoots("pid_speed_ki_sweep_paper.yaml"),
                                                continuous)
    assert paper.holds, paper.measured
    # The 1 kHz drive with its filter charged (the old Fig 10) is 3-13 points off: false.
    digital = claims.overshoot_matches_continuous(KI, _overshoots("pid_speed_ki_sweep.yaml"),
                                                  continuous)
    assert not digital.holds, digital.measured


def test_continuous_overshoot_is_the_closed_loop_of_the_plant_transfer_function() -> None:
    # Independently: scipy's step response of the closed loop from the bond graph's own transfer
    # function (not the hand-written ODE that pid_sampling uses).
    from scipy import signal

    from motor_sim.bondgraph import load_model
    from motor_sim.bondgraph.transfer import transfer_coefficients

    exp = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep_paper.yaml")[0]
    values = exp.plant_settings.model_values
    num, den = transfer_coefficients(
        load_model(exp.plant_settings.model_file), "voltage", "omega", values
    )
    ki = 800.0
    # PID(s) = (k_p s (T_f s + 1) + k_i (T_f s + 1) + k_d s^2) / (s (T_f s + 1))
    c_num = np.polyadd(np.polyadd(ps.KP * np.polymul([1.0, 0.0], [ps.TF, 1.0]),
                                  ki * np.array([ps.TF, 1.0])), [ps.KD, 0.0, 0.0])
    c_den = np.polymul([1.0, 0.0], [ps.TF, 1.0])
    open_num, open_den = np.polymul(c_num, num), np.polymul(c_den, den)
    closed = signal.TransferFunction(open_num, np.polyadd(open_den, open_num))
    _, y = signal.step(closed, T=np.linspace(0, 0.3, 60_001))
    assert ps.continuous_overshoot(values, ki) == pytest.approx(100 * (y.max() - 1), abs=1e-3)


def test_the_two_methods_agree_at_the_paper_setting_only() -> None:
    values = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep_paper.yaml")[0]
    values = values.plant_settings.model_values
    block_at_rest = ps.Rules("rest", "backward", "foh")  # pid_speed_ki_sweep_paper's PID
    for ki in (100.0, 800.0):
        gaps = [
            np.max(np.abs(ps.step_response(values, ki, period, block_at_rest)
                          - ps.step_response(values, ki, period, ps.Rules(*ps.OPAMP_NODE))))
            for period in (2e-5, 1e-3)
        ]
        assert gaps[0] <= SAME_RESULT_TOLERANCE < gaps[1]
