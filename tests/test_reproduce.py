"""servo-sim reproduce (in-process, shortened): every figure is drawn from the runs' data and
every claim is judged on numbers recomputed here."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from matplotlib.image import imread

from servo_sim.tools.reproduce import FIGURES, reproduce


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    return reproduce(
        tmp_path_factory.mktemp("rep") / "out", in_process=True, quick=True, progress=False
    )


def test_every_figure_is_written_and_not_blank(rep) -> None:
    for name in FIGURES:
        path = rep.out / name
        assert path.is_file(), name
        image = imread(path)
        assert (image[..., :3] < 0.9).mean() > 0.01, f"{name} looks blank"


def test_fig10_plots_the_recorded_speed_of_every_k_i(rep) -> None:
    lines = rep.figures["fig10_pid_ki_sweep.png"].axes_data["omega"]
    runs = rep.runs["pid_speed_ki_sweep"]
    for run in runs:
        ki = run.info["controller"]["gains"]["ki"]
        line = lines[f"k_i = {ki:g}/omega"]
        np.testing.assert_array_equal(line.y, run.table["omega"])
        np.testing.assert_array_equal(line.x, run.table["t"])
    assert len(runs) == 4


def test_fig11_is_the_error_phase_portrait(rep) -> None:
    lines = rep.figures["fig11_pid_phase.png"].axes_data["phase"]
    run = rep.runs["pid_speed_ki_sweep"][-1]
    ki = run.info["controller"]["gains"]["ki"]
    line = lines[f"k_i = {ki:g}/phase"]
    np.testing.assert_array_equal(line.x, run.table["error"])
    np.testing.assert_array_equal(line.y, run.table["error_rate"])


def test_fig15_and_fig18_show_the_control_and_its_parts(rep) -> None:
    for fig, scenario in (
        ("fig15_arsmc_control.png", "arsmc_general"),
        ("fig18_arsmc_motor_control.png", "arsmc_motor"),
    ):
        data = rep.figures[fig].axes_data
        run = rep.runs[scenario][0]
        u = next(v for k, v in data["u"].items() if k.endswith("/voltage"))
        np.testing.assert_array_equal(u.y, run.table["voltage"])
        parts = {k.split("/")[-1] for k in data["parts"]}
        assert {"u_a", "u_s1", "u_s2"} <= parts
    limits = [y for y, _ in rep.figures["fig18_arsmc_motor_control.png"].hlines["u"]]
    assert sorted(limits) == [-12.0, 12.0]


def test_bond_graph_and_ode_comparison_plots_their_difference(rep) -> None:
    data = rep.figures["bond_graph_vs_ode.png"].axes_data
    bg = rep.runs["open_loop_bond_graph"][0].table["omega"]
    ode = rep.runs["open_loop_ode"][0].table["omega"]
    diff = next(iter(data["difference"].values()))
    np.testing.assert_array_equal(diff.y, bg - ode)
    assert np.max(np.abs(diff.y)) < 1e-9 * np.max(np.abs(ode))


#: Claims of the paper that these runs show false: (figure, the claim's first 20 characters).
KNOWN_FALSE = {("Fig 11", "The position error i")}


def test_claims_are_judged_on_the_runs(rep) -> None:
    claims = {(c.figure, c.claim[:20]): c for c in rep.claims}
    overshoot = next(c for c in rep.claims if c.figure == "Fig 10")
    from servo_sim.analysis.metrics import compute_metrics

    measured = [
        compute_metrics(r.table, r.info)["overshoot"] or 0.0 for r in rep.runs["pid_speed_ki_sweep"]
    ]
    assert overshoot.holds == all(b > a for a, b in itertools.pairwise(measured))
    assert overshoot.holds
    # The paper's words read literally may be false, and are reported as false: Fig 11's
    # "position error increases with k_i" (the angle lag falls with k_i).
    false = {(c.figure, c.claim[:20]) for c in rep.claims if not c.holds}
    assert false == KNOWN_FALSE, [c for c in rep.claims if not c.holds]
    assert len(claims) == len(rep.claims)
    report = (rep.out / "REPORT.md").read_text()
    for name in FIGURES:
        assert f"({name})" in report
    assert report.count("| true |") == len(rep.claims) - len(KNOWN_FALSE)
    assert report.count("| false |") == len(KNOWN_FALSE)


def test_digital_rates_figure_plots_the_study_and_marks_both_bounds(rep) -> None:
    fig = rep.figures["fig18_digital_rates.png"]
    study = rep.study
    for layer in ("sign", "sat"):
        line = fig.axes_data["tv"][layer]
        runs = [r for r in study.runs if r.boundary_layer == layer]
        np.testing.assert_array_equal(line.x, [r.rate_hz for r in runs])
        np.testing.assert_array_equal(line.y, [r.metrics["chattering"] for r in runs])
    marked = sorted(rate for rate, _ in fig.vlines["tv"])
    bounds = [study.bounds[layer] for layer in ("sign", "sat")]
    expected = sorted(
        [1.0 / b.max_stable_period for b in bounds]
        + [1.0 / b.loop_max_stable_period for b in bounds]
    )
    np.testing.assert_allclose(marked, expected)
    # >= 16 log-spaced rates from 1 to 10 kHz for each switching function, and the radii drawn
    # are the ones the claim judged
    for layer in ("sign", "sat"):
        rates = np.array([r.rate_hz for r in study.runs if r.boundary_layer == layer])
        assert len(rates) >= 16 and rates[0] == 1000.0 and rates[-1] == 10000.0
        steps = np.diff(np.log10(rates))
        np.testing.assert_allclose(steps, steps.mean(), rtol=0.25)
        drawn = fig.axes_data["radius"][f"{layer}/with L"].y
        judged = [r.radius for r in study.rate_runs() if r.boundary_layer == layer]
        np.testing.assert_array_equal(drawn, judged)
    report = (rep.out / "REPORT.md").read_text()
    assert "why sliding mode chatters" in report
    assert "1 kHz, filter at rest [%]" in report and "derivative kick alone" in report
    for claim in rep.claims:
        assert claim.criterion and claim.criterion.replace("|", "\\|") in report


def test_bond_graph_controllers_are_drawn_run_and_judged(rep) -> None:
    from servo_sim.tools.reproduce_bond_graph import FIGURES as BG_FIGURES

    for name in BG_FIGURES:
        image = imread(rep.out / name)
        assert (image[..., :3] < 0.9).mean() > 0.005, f"{name} looks blank"
    judged = {c.figure: c for c in rep.claims if c.figure in ("Fig 8", "Fig 9/10", "Fig 16-18")}
    assert set(judged) == {"Fig 8", "Fig 9/10", "Fig 16-18"}
    assert all(c.holds for c in judged.values()), judged
    # at the paper's setting both start from rest: the first command is the kick k_p + k_d/T_f
    bg = rep.runs["pid_speed_bond_graph"][0].table["voltage_command"]
    block = rep.runs["pid_speed_ki_sweep"][0].table["voltage_command"]
    assert bg[0] == pytest.approx(11.0, rel=1e-12) and block[0] == pytest.approx(11.0, rel=1e-12)
    # the 1 kHz block PID starts charged: k_p alone
    assert rep.runs["pid_speed_ki_sweep_1khz"][0].table["voltage_command"][0] == pytest.approx(1.0)
    assert "Controllers as bond graphs" in (rep.out / "REPORT.md").read_text()


def test_the_same_files_whatever_the_number_of_workers(rep, tmp_path, monkeypatch) -> None:
    """Run in line (one worker), every bag, figure and REPORT.md is the parallel run's, byte for
    byte; run.json differs only by its wall-clock fields."""
    from servo_sim.tools import parallel

    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    serial = reproduce(tmp_path / "serial", in_process=True, quick=True, progress=False)
    files = sorted(p.relative_to(rep.out) for p in rep.out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(serial.out) for p in serial.out.rglob("*") if p.is_file())
    clock = {"started_unix", "wall_time"}
    for name in files:
        a, b = (rep.out / name).read_bytes(), (serial.out / name).read_bytes()
        if name.name == "run.json":
            a_info, b_info = json.loads(a), json.loads(b)
            assert {k: v for k, v in a_info.items() if k not in clock} == {
                k: v for k, v in b_info.items() if k not in clock
            }, name
        else:
            assert a == b, name
