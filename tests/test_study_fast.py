"""A chunk set up and measured as arrays gives the per-set path's rows bit for bit."""

from __future__ import annotations

import io

import numpy as np
import pyarrow.parquet as pq
import pytest

from motor_sim import models
from motor_sim.equation_stack import equation_stack
from servo_sim import paths
from servo_sim.sim.batch import run_plan
from servo_sim.study import fast_sets
from servo_sim.study.chunks import (
    ChunkTask,
    _run_chunk_per_set,
    base_experiment,
    check_runnable,
    run_chunk,
)
from servo_sim.study.criteria import from_cli
from servo_sim.study.spec import draw_values, parse_spec

EXPERIMENTS = paths.config_dir() / "experiments"

CASES = {
    # Invalid sets of both kinds (negative load inertia: PlantError; negative k_s: GainError),
    # a varied initial state, voltage limit, gear efficiency and the law's own clamp.
    "arsmc": (
        "arsmc_motor.yaml",
        (
            "plant.model.load_inertia=normal(0.002,0.002)",
            "controllers.0.gains.k_s=normal(50,30)",
            "plant.initial_position=uniform(-0.5,0.5)",
            "plant.voltage_max=uniform(1,14)",
            "plant.model.gear_efficiency=uniform(0.6,1.0)",
            "controllers.0.gains.u_max=uniform(2,13)",
        ),
        ("iae<=0.0088", "|inertia_error_relative|<=0.3", "time_at_limit<=0.005"),
    ),
    # A step reference: the metrics of every set come from compute_metrics (step_info).
    "pid": (
        "pid_speed_ki_sweep.yaml",
        ("controllers.0.gains.ki=uniform(0,200)", "plant.model.load_inertia=uniform(0,0.004)"),
        ("overshoot<=10",),
    ),
}


def _task(case: str, n: int, seed: int = 4) -> tuple[ChunkTask, object]:
    name, mc, criteria = CASES[case]
    path = str(EXPERIMENTS / name)
    overrides = (("duration", 0.02),)
    base = base_experiment(path, overrides)
    spec = parse_spec(base, monte_carlo=mc, samples=n, seed=seed)
    task = ChunkTask(
        path, overrides, spec.parameters, 0, draw_values(spec), tuple(from_cli(criteria))
    )
    return task, base


def _bytes(table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


@pytest.mark.parametrize("case", sorted(CASES))
def test_array_path_equals_the_per_set_path(case):
    task, base = _task(case, 60)
    prepared = fast_sets.prepare(base, task.params, task.values)
    assert prepared is not None, "the chunk did not take the array path"
    fast, slow = run_chunk(task), _run_chunk_per_set(task, base)
    errors = [e for e in slow.column("error").to_pylist() if e]
    if case == "arsmc":  # both kinds of invalid set occur, and both verdicts
        assert any("load_inertia" in e for e in errors) and any("k_s" in e for e in errors)
        passed = slow.column("passed").to_pylist()
        assert True in passed and passed.count(False) > len(errors)
    for name in slow.column_names:
        assert fast.column(name).to_pylist() == slow.column(name).to_pylist() or (
            fast.column(name).equals(slow.column(name))
        ), name
    assert _bytes(fast) == _bytes(slow)


def test_a_set_with_non_finite_samples_takes_the_per_set_metrics():
    """A set whose law overflows (k_s s = -inf; the clamp keeps u finite) is measured by
    compute_metrics itself, with the same row."""
    task, base = _task("arsmc", 8)
    j = int(np.flatnonzero(task.values["plant.model.load_inertia"] >= 0)[0])
    task.values["controllers.0.gains.k_s"][j] = 1e308
    task.values["plant.initial_position"][j] = 10.0  # s = c e - 1 = 49 rad/s: k_s s overflows
    prepared = fast_sets.prepare(base, task.params, task.values)
    batch = run_plan(prepared.plan)
    b = prepared.valid.index(j)
    assert not np.isfinite(batch.signals["u_s1"][b]).all()
    assert np.isfinite(batch.signals["u_s1"][b - 1 if b else b + 1]).all()
    assert _bytes(run_chunk(task)) == _bytes(_run_chunk_per_set(task, base))


def test_equation_stack_is_derive_per_set():
    path = str(paths.config_dir() / "models" / "dc_motor.yaml")
    defaults = models.summary(path).defaults()
    rng = np.random.default_rng(7)
    n = 40
    values = {k: np.full(n, v) for k, v in defaults.items()}
    values["load_inertia"] = rng.uniform(0, 0.01, n)
    values["gear_efficiency"] = rng.uniform(0.5, 1.0, n)
    values["armature_resistance"] = rng.lognormal(1.0, 0.3, n)
    stack = equation_stack(path, "bond_graph", values, n, defaults)
    for i in range(n):
        eqs = models.equations(path, {k: float(v[i]) for k, v in values.items()})
        for name in ("A", "B", "C", "D"):
            np.testing.assert_array_equal(stack.matrices[name][i], getattr(eqs, name), name)
        for j, r in enumerate(eqs.nonlinear):
            np.testing.assert_array_equal(stack.matrices["G"][i, :, j], r.effort_gain)
            assert stack.coulomb_levels[i, j] == r.coulomb_level


@pytest.mark.parametrize("first", ["invalid", "valid"])
def test_an_invalid_first_set_is_its_rows_error_not_the_studys(first):
    """The study's up-front check tries the first valid set: a negative load inertia in set 0
    is that set's error row, as it is in any later set (it refused the whole study)."""
    path = str(EXPERIMENTS / "arsmc_motor.yaml")
    overrides = (("duration", 0.01),)
    base = base_experiment(path, overrides)
    spec = parse_spec(base, grid=["plant.model.load_inertia=-1e-6,1e-5"])
    values = draw_values(spec)
    if first == "valid":
        values = {k: v[::-1].copy() for k, v in values.items()}
    task = ChunkTask(path, overrides, spec.parameters, 0, values, ())
    check_runnable(task)
    errors = run_chunk(task).column("error").to_pylist()
    bad = 0 if first == "invalid" else 1
    assert "model.load_inertia: -1e-06 kg m^2 is outside" in errors[bad]
    assert errors[1 - bad] is None


def test_a_chunk_with_no_valid_set_has_nothing_to_check():
    path = str(EXPERIMENTS / "arsmc_motor.yaml")
    base = base_experiment(path, ())
    spec = parse_spec(base, grid=["plant.model.load_inertia=-2e-6,-1e-6"])
    check_runnable(ChunkTask(path, (), spec.parameters, 0, draw_values(spec), ()))
