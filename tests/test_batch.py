"""The vectorised batch equals a loop of single in-process runs."""

from __future__ import annotations

import numpy as np
import pytest

from servo_sim import paths
from servo_sim.experiment import load_experiment, load_experiments
from servo_sim.sim.batch import BatchError, simulate_batch, variant
from servo_sim.sim.loop import simulate

EXPERIMENTS = paths.config_dir() / "experiments"


def _assert_same(batch, exps):
    for i, exp in enumerate(exps):
        single = simulate(exp)
        got = batch.run(i)
        np.testing.assert_array_equal(got.stamp_ns, single.stamp_ns)
        assert got.source == single.source
        for f, a in single.plant.items():
            np.testing.assert_allclose(got.plant[f], a, rtol=1e-12, atol=1e-12, err_msg=f)
        node = batch.node
        np.testing.assert_allclose(got.commands[node], single.commands[node], rtol=1e-12,
                                   atol=1e-11)  # fmt: skip
        for s, a in single.signals[node].items():
            np.testing.assert_allclose(got.signals[node][s], a, rtol=1e-10, atol=1e-10, err_msg=s)
        for q, a in single.reference.items():
            np.testing.assert_array_equal(got.reference[q], a)
        assert got.clamped_commands == single.clamped_commands
        assert got.rejected_commands == single.rejected_commands


@pytest.mark.parametrize(
    ("antiwindup", "start"),
    [("back_calculation", "charged"), ("conditional", "charged"), ("none", "charged"),
     ("back_calculation", "rest")],
)  # fmt: skip
def test_pid_ki_sweep_equals_single_runs(antiwindup, start):
    base = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep.yaml")[0]
    exps = [
        variant(base, gains={"ki": ki, "antiwindup": antiwindup, "u_min": -2.0, "u_max": 2.0,
                             "derivative_filter_start": start},
                plant={"duration": 0.1})
        for ki in (50.0, 400.0, 1600.0)
    ]  # fmt: skip
    _assert_same(simulate_batch(exps), exps)


def test_arsmc_inertia_monte_carlo_equals_single_runs():
    base = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    mv = base.plant_settings.model_values
    reflected = mv["gear_ratio"] ** 2 * mv["rotor_inertia"]
    exps = [
        variant(base, model={"load_inertia": j * reflected}, plant={"duration": 0.5})
        for j in (0.0, 0.2, 0.5)
    ]
    batch = simulate_batch(exps)
    assert batch.size == 3
    _assert_same(batch, exps)
    assert np.nanmax(np.abs(batch.command)) == 12.0  # the law's 12 V clamp is exercised


def test_coulomb_friction_is_refused():
    base = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    exp = variant(base, model={"load_coulomb_friction": 0.01}, plant={"duration": 0.01})
    with pytest.raises(BatchError, match="Coulomb friction"):
        simulate_batch([exp])


def test_differing_structure_is_refused():
    base = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep.yaml")[0]
    a = variant(base, plant={"duration": 0.01})
    b = variant(base, plant={"duration": 0.02})
    with pytest.raises(BatchError, match="steps"):
        simulate_batch([a, b])
