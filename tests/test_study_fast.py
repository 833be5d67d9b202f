"""A chunk set up and measured as arrays gives the per-set path's rows bit for bit; which sets
the batch runs and which the scalar loop."""

from __future__ import annotations

import io

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from motor_sim import models
from motor_sim.equation_stack import equation_stack
from servo_sim import paths
from servo_sim.sim.batch import run_plan
from servo_sim.study import engines, fast_sets
from servo_sim.study.chunks import (
    ChunkTask,
    _run_chunk_per_set,
    base_experiment,
    check_runnable,
    default_chunk_size,
    run_chunk,
)
from servo_sim.study.criteria import from_cli
from servo_sim.study.scalar_sets import scalar_set
from servo_sim.study.sets import set_experiment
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


def _grid_task(name: str, grid: list[str], duration: float = 0.02) -> tuple[ChunkTask, object]:
    path = str(EXPERIMENTS / name)
    overrides = (("duration", duration),)
    base = base_experiment(path, overrides)
    spec = parse_spec(base, grid=grid)
    return ChunkTask(path, overrides, spec.parameters, 0, draw_values(spec), ()), base


@pytest.mark.parametrize(
    "friction", ["0,1.5,0,0.7", "1.5,0", "0.7,1.5"], ids=["mixed", "one batch set", "no batch set"]
)
def test_friction_sets_take_the_scalar_loop_the_others_the_array_path(friction):
    """Sets with Coulomb friction above zero leave the batch plan for the scalar loop, the
    rest stay on the array path; the rows are the per-set path's (which decides per set too)
    byte for byte, and each row names its engine."""
    task, base = _grid_task(
        "arsmc_general.yaml",
        [f"plant.model.coulomb_friction={friction}", "controllers.0.gains.k_s=10,15"],
    )
    levels = task.values["plant.model.coulomb_friction"]
    prepared = fast_sets.prepare(base, task.params, task.values)
    assert prepared is not None, "the chunk did not take the array path"
    assert prepared.scalar == [j for j in range(task.size) if levels[j] > 0]
    assert prepared.valid == [j for j in range(task.size) if levels[j] == 0]
    assert (prepared.plan is None) == (not prepared.valid)
    fast = run_chunk(task)
    engine = ["scalar" if v > 0 else "batch" for v in levels]
    assert fast.column("engine").to_pylist() == engine
    assert fast.column("error").null_count == task.size
    assert _bytes(fast) == _bytes(_run_chunk_per_set(task, base))


@pytest.mark.parametrize(
    ("name", "engine", "refusal"),
    [
        ("arsmc_motor.yaml", "batch", None),
        ("pid_speed_ki_sweep.yaml", "batch", None),
        ("arsmc_motor_load_step.yaml", "batch", None),  # load-torque events: the load profile
        ("arsmc_general.yaml", "scalar", None),  # its plant: Coulomb friction 1.5 N m
        ("smc_general.yaml", "scalar", "controller type 'smc'"),
        ("lti_position.yaml", "scalar", "controller type 'lti'"),
        ("pid_speed_bond_graph.yaml", "scalar", "controller type 'bond_graph'"),
        ("open_loop_step.yaml", "scalar", "open loop"),
        ("pid_speed_loop_whole.yaml", "scalar", "open loop"),
    ],
)
def test_the_engine_of_each_shipped_experiment(name, engine, refusal):
    base = base_experiment(str(EXPERIMENTS / name))
    assert engines.engine_of(base) == engine
    found = engines.structure_refusal(base)
    assert found == refusal if refusal is None else refusal in found


def test_an_event_the_batch_does_not_step_sends_the_study_to_the_scalar_loop(tmp_path):
    """The batch steps no scheduled event but load-torque ones (part of the load profile): a
    gain change at t = 0.02 s was silently lost when such a study ran in the batch."""
    data = yaml.safe_load((EXPERIMENTS / "arsmc_motor.yaml").read_text())
    data["parameters"] = str((EXPERIMENTS / data["parameters"]).resolve())
    data["events"] = [
        {"t": 0.02, "kind": "parameter", "node": "arsmc_controller", "name": "k_s", "value": 5.0}
    ]
    path = tmp_path / "arsmc_motor_gain_event.yaml"
    path.write_text(yaml.safe_dump(data))
    base = base_experiment(str(path), (("duration", 0.05),))
    assert "a parameter event at t = 0.02 s" in engines.structure_refusal(base)
    spec = parse_spec(base, grid=["controllers.0.gains.k=5,15"])
    task = ChunkTask(str(path), (("duration", 0.05),), spec.parameters, 0, draw_values(spec), ())
    table = run_chunk(task)
    assert table.column("engine").to_pylist() == ["scalar", "scalar"]
    for j, k in enumerate((5.0, 15.0)):
        exp = set_experiment(base, spec.parameters, {"controllers.0.gains.k": k})
        metrics, _, _ = scalar_set(exp)
        assert table.column("iae")[j].as_py() == metrics["iae"]


def test_a_set_whose_plant_cannot_be_set_up_is_its_rows_error_on_either_engine():
    """An initial current on a model without one: that set's row error, whether its engine
    would have been the batch (ARSMC) or the scalar loop (SMC), and not the study's."""
    for name, grid, engine in (
        ("arsmc_general.yaml", ["plant.model.coulomb_friction=0", "plant.initial_current=0,0.5"],
         "batch"),
        ("smc_general.yaml", ["plant.initial_current=0,0.5"], "scalar"),
    ):  # fmt: skip
        task, _ = _grid_task(name, grid)
        check_runnable(task)
        table = run_chunk(task)
        assert table.column("error").to_pylist() == [
            None,
            "initial_current: the model has no armature current",
        ], name
        assert table.column("engine").to_pylist() == [engine, None], name


def test_scalar_chunks_are_sized_for_the_loop():
    assert default_chunk_size(20_000, engines.SCALAR) == 1
    assert default_chunk_size(999, engines.SCALAR) == 20
    assert default_chunk_size(1000) == 999  # the batch's: ~128 MB of traces
