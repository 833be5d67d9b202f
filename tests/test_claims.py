"""Every claim criterion of REPORT.md (servo_sim.analysis.claims) says false on a configuration
where its claim is false, run in-process with the shipped classes; the true cases are the
reproduction's own runs (tests/test_reproduce.py asserts they all hold)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from controllers.motor_design import voltage_referred_model
from servo_sim.analysis import claims
from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.loop import simulate
from servo_sim.tools.digital_study import run_info, run_study, trace_table

EXPERIMENTS = config_dir() / "experiments"


def run(file: str, overrides: dict | None = None) -> list[tuple[dict, dict]]:
    """(table, run info) of each experiment of ``file`` (a sweep gives several)."""
    out = []
    for exp in load_experiments(EXPERIMENTS / file, overrides or {}):
        node = exp.controllers[0].node if exp.controllers else "voltage_source"
        out.append((trace_table(simulate(exp), node), run_info(exp)))
    return out


@pytest.fixture(scope="module")
def digital_motor():
    """Figs 17/18 as a 1 kHz digital drive with sign(s): the claims of section 4.4 are false."""
    return run("arsmc_motor_1khz.yaml", {"duration": 3.0})[0]


@pytest.fixture(scope="module")
def fig15():
    return run("arsmc_general.yaml", {"duration": 3.0})[0]


def pid_sweep(ki: list[float]):
    runs = run("pid_speed_ki_sweep.yaml", {"sweep": {"controllers.0.gains.ki": ki}})
    return [info["controller"]["gains"]["ki"] for _, info in runs], [t for t, _ in runs]


def test_overshoot_claim_is_false_for_overdamped_gains() -> None:
    from servo_sim.analysis.metrics import compute_metrics

    ki, tables = pid_sweep([10.0, 20.0, 40.0])  # no overshoot at all: nothing increases
    overshoot = [compute_metrics(t)["overshoot"] or 0.0 for t in tables]
    assert not claims.overshoot_increases(ki, overshoot).holds
    assert claims.overshoot_increases([1.0, 2.0], [0.0, 1.0]).holds


def test_convergence_claim_is_false_without_integral_action() -> None:
    _, tables = pid_sweep([0.0])  # P + D on the tach loop: e settles at 1/(1 + k_p k_t G(0))
    claim = claims.trajectories_converge(tables)
    exp = load_experiments(config_dir() / "experiments" / "pid_speed_ki_sweep.yaml")[0]
    dc_gain = 1.0 / voltage_referred_model(exp.plant_settings.model_values).damping  # rad/s/V
    assert not claim.holds and f"{1.0 / (1.0 + dc_gain):.2e}" in claim.measured


def test_fig11_read_literally_is_false_the_lag_falls_with_ki() -> None:
    # The paper: "the position error increases with k_i". The angle lag of the speed step falls
    # with k_i (more integral action catches up sooner): false, and reported as false.
    ki, tables = pid_sweep([100.0, 200.0, 400.0, 800.0])
    claim = claims.position_error_increases(ki, tables)
    assert not claim.holds, claim.measured
    # The criterion can hold: ordered by -k_i the same lags increase.
    assert claims.position_error_increases([-k for k in ki], tables).holds


def test_smc_worse_claim_is_false_with_the_laws_swapped(fig15) -> None:
    smc = run("smc_general.yaml", {"duration": 3.0})[0][0]
    assert claims.smc_worse_than_arsmc(smc, fig15[0]).holds
    assert not claims.smc_worse_than_arsmc(fig15[0], smc).holds


def test_arsmc_tracking_claim_is_false_for_the_simple_smc() -> None:
    smc = run("smc_general.yaml", {"duration": 3.0})[0][0]
    assert not claims.arsmc_tracks(smc).holds


def test_projection_claim_is_decided_by_running_the_law_without_it(fig15) -> None:
    """Fig 15 beside eq 19 as printed (no clip) and eq 18 with no projection (3 s each)."""
    paper = {"inertia_min": 0.5, "inertia_max": 1.5}
    eq19 = run("arsmc_general.yaml", {"duration": 3.0, "controllers.0.gains.projection": "eq19"})
    none = run("arsmc_general.yaml", {"duration": 3.0, "controllers.0.gains.projection": "none"})
    claim = claims.projection_bounds(fig15[0], paper, eq19[0][0], none[0][0])
    assert claim.holds, claim.measured
    # A reproduction that integrates eq 19 without the clip: J_hat leaves [0.5, 1.5], false.
    assert not claims.projection_bounds(eq19[0][0], paper, eq19[0][0], none[0][0]).holds
    # Wider bounds [0.1, 3] let the estimate leave the paper's [0.5, 1.5]: false.
    wide = {"controllers.0.gains.inertia_min": 0.1, "controllers.0.gains.inertia_max": 3.0}
    table = run("arsmc_general.yaml", {"duration": 3.0, **wide})[0][0]
    assert not claims.projection_bounds(table, paper, eq19[0][0], none[0][0]).holds


def test_eq19_as_printed_crosses_the_bounds_and_no_projection_diverges() -> None:
    # The fidelity review's independent run: eq 19 unclipped at 1 kHz lets J_hat reach about
    # -7 and +9 from J_hat(0) = 1 with max |u| near 600-900; without projection the loop diverges.
    (eq19, _), = run("arsmc_general.yaml", {"controllers.0.gains.projection": "eq19"})
    (none, _), = run("arsmc_general.yaml", {"controllers.0.gains.projection": "none"})
    j = np.asarray(eq19["inertia_estimate"])
    assert np.nanmin(j) < -5.0 and np.nanmax(j) > 5.0
    assert 300.0 < np.nanmax(np.abs(eq19["voltage_command"])) < 2000.0
    assert not np.all(np.isfinite(none["voltage_command"])) or np.nanmax(
        np.abs(none["voltage_command"])
    ) > 1e6


def test_fig17_position_claim_is_false_for_the_1khz_drive_on_the_double_damping_motor() -> None:
    # On the physical motor the 1 kHz sign(s) drive still tracks within 0.0083 rad (the claim
    # holds there); on the old default's double-damping plant it does not.
    table, _ = run(
        "arsmc_motor_1khz.yaml",
        {"duration": 3.0, "parameters": "../motor_sim_double_damping.yaml"},
    )[0]
    assert not claims.motor_position_tracks(table).holds


def test_fig17_speed_claim_is_false_for_the_1khz_drive(digital_motor) -> None:
    claim = claims.motor_speed_smooth(digital_motor[0])
    assert not claim.holds


@pytest.fixture(scope="module")
def motor_sat_and_sign():
    sat = run("arsmc_motor.yaml", {"duration": 3.0})[0]
    sign = run("arsmc_motor.yaml", {"duration": 3.0, "controllers.0.gains.boundary_layer": "sign"})
    return sat, sign[0]


def test_fig18_less_oscillation_compares_the_same_motor_with_sign(motor_sat_and_sign) -> None:
    (sat, _), (sign, _) = motor_sat_and_sign
    assert claims.less_oscillation(sat, sign).holds
    assert not claims.less_oscillation(sign, sat).holds  # the sign(s) drive oscillates more


def test_figs17_18_run_inside_the_boundary_layer_and_sign_does_not(motor_sat_and_sign) -> None:
    (sat, sat_info), (sign, sign_info) = motor_sat_and_sign
    claim = claims.inside_boundary_layer(sat, sat_info["controller"]["gains"])
    assert claim.holds, claim.measured
    assert not claims.inside_boundary_layer(sign, sign_info["controller"]["gains"]).holds
    # A layer much thinner than |s| ever gets (1e-4 rad/s): the criterion says false.
    thin = {**sat_info["controller"]["gains"], "boundary_width": 1e-4}
    assert not claims.inside_boundary_layer(sat, thin).holds


def test_fig18_small_control_claim_is_false_for_the_1khz_drive(digital_motor) -> None:
    claim = claims.small_control(*digital_motor)
    assert not claim.holds and "max |u| = 12 V" in claim.measured


def test_bond_graph_claim_is_false_against_a_changed_resistance() -> None:
    bg = run("open_loop_step.yaml", {"plant.plant_equations": "bond_graph"})[0][0]
    ode = run(
        "open_loop_step.yaml",
        {"plant.plant_equations": "ode", "plant.model.armature_resistance": 3.13 * 1.01},
    )[0][0]
    assert not claims.bond_graph_equals_ode(bg, ode).holds


def test_same_samples_claim_is_false_for_another_gain() -> None:
    short = {"duration": 0.05}
    a = run("arsmc_motor.yaml", short)[0][0]
    b = run("arsmc_motor.yaml", {**short, "controllers.0.gains.k": 15.0})[0][0]
    columns = ("theta", "omega", "voltage", "voltage_command")
    assert claims.same_samples(a, run("arsmc_motor.yaml", short)[0][0], columns).holds
    assert not claims.same_samples(a, b, columns).holds


@pytest.fixture(scope="module")
def rates_study():
    """The study around the two bounds of sat(s/phi): 1.4 kHz lies just past the exact loop's
    0.70 ms, 1.6, 1.8 and 2 kHz between it and the first-order 0.50 ms."""
    rates = (1000.0, 1400.0, 1600.0, 1800.0, 2000.0)
    return run_study(EXPERIMENTS / "arsmc_motor.yaml", duration=2.5, rates=rates)


def test_chattering_prediction_holds_with_the_inductance_and_fails_without(rates_study) -> None:
    """The exact sampled loop predicts every run; predicting with the first-order bound (the
    old claim's predictor, inductance neglected) mispredicts the sat runs between the bounds,
    which run smooth (0 s at the limit) although |rho| > 1 there."""
    study = rates_study
    runs = study.rate_runs()
    args = (study.loop_max_period, study.k, study.v_max, study.max_period)
    claim = claims.bound_predicts_chattering(runs, *args)
    assert claim.holds, claim.measured
    assert "10 of 10 predicted; mispredicted: none" in claim.measured
    assert "without L would mispredict 3: sat: 1.6, 1.8, 2 kHz" in claim.measured
    by = {r.label: r for r in runs}
    assert by["1.4 kHz sat"].radius > 1.0 and by["1.4 kHz sat"].steady_time_at_limit > 0.0
    assert "at it less than 50% of that time: 1.4 kHz sat" in claim.measured  # the old rule
    for label in ("1.6 kHz sat", "1.8 kHz sat", "2 kHz sat"):
        run = by[label]
        assert run.radius < 1.0 < run.radius_without_l and run.steady_time_at_limit == 0.0
    first_order = [dataclasses.replace(r, radius=r.radius_without_l) for r in runs]
    wrong = claims.bound_predicts_chattering(first_order, *args)
    assert not wrong.holds
    assert "7 of 10 predicted" in wrong.measured
    for label in ("1.6 kHz sat", "1.8 kHz sat", "2 kHz sat"):
        assert label in wrong.measured.split("mispredicted: ")[1]


def test_chattering_prediction_lists_each_misprediction_and_the_count() -> None:
    """Two runs the exact loop gets wrong (a stable loop at the limit, an unstable one smooth)
    and one it gets right: false, '1 of 3 predicted', each named with its radius and share."""
    runs = [
        _rate_run(1 / 1250, steady=0.0, radius=1.07),
        _rate_run(1 / 5000, steady=0.25, radius=0.99),
        _rate_run(1 / 10000, steady=0.0, radius=0.99),
    ]
    claim = claims.bound_predicts_chattering(runs, {"sat": 7e-4}, 15.0, 12.0)
    assert not claim.holds
    assert "1 of 3 predicted; mispredicted: 1.25 kHz sat (radius 1.07, at the limit 0% of t " in (
        claim.measured
    )
    assert "5 kHz sat (radius 0.99, at the limit 25% of t >= 2 s)" in claim.measured
    sign = dataclasses.replace(runs[2], boundary_layer="sign", steady_time_at_limit=1.0)
    assert claims.bound_predicts_chattering([sign], {"sign": 1e-3}, 15.0, 12.0).holds  # k >= V_max
    assert not claims.bound_predicts_chattering([sign], {"sign": 1e-3}, 11.0, 12.0).holds


def _rate_run(period: float, steady: float, radius: float) -> claims.RateRun:
    """A sat run of 3 s with a 1 s steady window and the first-order |rho| = radius."""
    return claims.RateRun(period, "sat", 0.0, 3.0, steady, 1.0, radius, radius)


def test_a_study_sharing_the_scenario_run_equals_the_study_that_runs_it(tmp_path) -> None:
    """reproduce hands the study its Figs 17/18 run (recorded, read back) for the 10 kHz sat
    case instead of running it again: the same samples bit for bit, and the same metrics up to
    the round-off of t (the bag's sec + nanosec against the loop's ns * 1e-9)."""
    from servo_sim.analysis.loaded_run import load_run, run_metrics
    from servo_sim.sim.in_process import run_in_process
    from servo_sim.tools.digital_study import submit_study
    from servo_sim.tools.parallel import InlineExecutor

    path, rates = EXPERIMENTS / "arsmc_motor.yaml", (1000.0, 10000.0)
    exp = load_experiments(path, {"duration": 0.5})[0]
    result = run_in_process(exp, tmp_path / "run", progress=False)
    loaded = load_run(result.out, data=result.data)
    shared = (loaded.table, loaded.info, run_metrics(loaded))
    assemble = submit_study(InlineExecutor(), path, 0.5, rates, shared=exp)
    with pytest.raises(ValueError, match="shares a run"):
        assemble()
    reused = assemble(shared=shared)
    whole = run_study(path, duration=0.5, rates=rates)
    assert [(r.rate_hz, r.boundary_layer) for r in reused.runs] == [
        (r.rate_hz, r.boundary_layer) for r in whole.runs
    ]
    for a, b in zip(reused.runs, whole.runs, strict=True):
        assert a.metrics.keys() == b.metrics.keys()
        for key, value in b.metrics.items():
            if isinstance(value, float):
                assert a.metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
            else:
                assert a.metrics[key] == value, key
        np.testing.assert_allclose(a.table["t"], b.table["t"], rtol=1e-15, atol=0.0)
        for column in set(a.table) & set(b.table) - {"t"}:
            assert a.table[column].tobytes() == b.table[column].tobytes(), column
    assert reused.bounds == whole.bounds and (reused.k, reused.v_max) == (whole.k, whole.v_max)
    # Another experiment shares nothing: every case runs.
    other = load_experiments(path, {"duration": 0.5, "controllers.0.gains.k": 15.0})[0]
    assert len(submit_study(InlineExecutor(), path, 0.5, rates, shared=other)().runs) == 4


def test_metrics_cli_reports_over_9s_at_the_limit_for_the_1khz_drive(tmp_path) -> None:
    """`servo-sim metrics DIR --json`: the law clamps u to +-12 V (so the drive never does),
    and time_at_limit counts it: > 9 s of the 10 s run; the 10 kHz default is never there."""
    from servo_sim.sim.in_process import run_in_process

    exp = load_experiments(EXPERIMENTS / "arsmc_motor_1khz.yaml")[0]
    out = run_in_process(exp, tmp_path / "digital", progress=False).out
    result = subprocess.run(
        [sys.executable, "-m", "servo_sim.cli", "metrics", str(out), "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    m = next(iter(json.loads(result.stdout).values()))
    assert m["time_at_limit"] > 9.0 and m["time_at_law_limit"] > 9.0
    assert m["saturation_time"] == 0.0  # what the old metric saw
    assert np.isclose(m["max_abs_voltage"], 12.0)


def test_fig13_sliding_decay_holds_at_c_and_fails_for_another_slope() -> None:
    (smc, _), = run("smc_general.yaml", {"duration": 8.0})
    claim = claims.sliding_decay(smc, 0.5)
    assert claim.holds, claim.measured
    # A reproduction with another surface slope (c = 1) decays twice as fast: false at c = 0.5.
    (fast, _), = run("smc_general.yaml", {"duration": 8.0, "controllers.0.gains.c": 1.0})
    assert not claims.sliding_decay(fast, 0.5).holds
    # Without switching (k = 0) the friction keeps it off the surface: false.
    (off, _), = run("smc_general.yaml", {"duration": 8.0, "controllers.0.gains.k": 0.0})
    assert not claims.sliding_decay(off, 0.5).holds
