"""Figures of synthetic runs: what was drawn (PlotResult.axes_data) and the PNG written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from servo_sim.analysis import plots

N = 1500
T = np.linspace(0.0, 3.0, N)
EVENTS = [
    {"t": 1.0, "kind": "load_torque", "label": "load step"},
    {"t": 2.2, "kind": "swap", "label": "swap to SMC"},
]


def closed_loop_run(ki: float, *, with_arsmc: bool = True) -> tuple[dict, dict]:
    """A damped-sine tracking run with every closed-loop column, and its run_info."""
    decay = np.exp(-ki * T)
    error = 0.25 * decay * np.cos(6.0 * T)
    error_rate = np.gradient(error, T)
    table = {
        "t": T,
        "theta": np.sin(T) + error,
        "omega": np.cos(T) + error_rate,
        "theta_ref": np.sin(T),
        "omega_ref": np.cos(T),
        "error": error,
        "error_rate": error_rate,
        "voltage_command": 20.0 * decay * np.sin(9.0 * T),
        "current": 0.5 * decay * np.cos(9.0 * T),
    }
    table["voltage"] = np.clip(table["voltage_command"], -12.0, 12.0)
    if with_arsmc:
        table.update(
            sliding_surface=15.0 * error + error_rate,
            inertia_estimate=1.0 + 0.4 * decay * np.cos(4.0 * T),
            u_a=np.sin(T),
            u_s1=-15.0 * (15.0 * error + error_rate) / 20.0,
            u_s2=-6.01 * np.sign(np.sin(40.0 * T)),
        )
    info = {
        "experiment": {"name": "arsmc_sine"},
        "controller": {
            "type": "arsmc",
            "gains": {"ki": ki, "inertia_min": 0.5, "inertia_max": 1.5, "gamma": 200.0},
            "true_inertia": 1.0,
        },
        "parameters": {
            "motor_sim": {"voltage_max": 12.0, "saturation_enabled": True},
            "recorder": {"output": f"/tmp/run_{ki}/bag"},  # differs, but is no setting
        },
        "events": EVENTS,
    }
    return table, info


def two_runs() -> list[plots.Run]:
    runs = [closed_loop_run(2.0), closed_loop_run(5.0)]
    labels = plots.legend_labels([info for _, info in runs])
    return [(label, table, info) for label, (table, info) in zip(labels, runs, strict=True)]


@pytest.fixture(scope="module")
def full(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[plots.Run], dict]:
    """plot_all on two ARSMC-like runs, rendered once for the module: runs, {file name: result}."""
    runs = two_runs()
    results = plots.plot_all(runs, tmp_path_factory.mktemp("full"))
    return runs, {result.path.name: result for result in results}


def assert_real_png(path: Path) -> None:
    """A PNG of more than 10 kB with a good share of non-white pixels."""
    assert path.is_file()
    assert path.stat().st_size > 10_000
    image = imread(path)
    non_white = np.any(image[..., :3] < 0.9, axis=-1)
    assert non_white.mean() > 0.01, f"{path.name}: {non_white.mean():.3%} non-white pixels"


def test_legend_labels_name_what_differs() -> None:
    infos = [closed_loop_run(2.0)[1], closed_loop_run(5.0)[1]]
    assert plots.legend_labels(infos) == ["k_i = 2", "k_i = 5"]
    infos[1]["controller"]["gains"]["gamma"] = 50.0
    assert plots.legend_labels(infos) == ["k_i = 2, γ = 200", "k_i = 5, γ = 50"]
    # The same gain as a node parameter is not repeated; plant parameters use their symbol.
    a, b = closed_loop_run(2.0)[1], closed_loop_run(2.0)[1]
    a["parameters"]["motor_sim"]["model"] = {"inertia": 1.0}
    b["parameters"]["motor_sim"]["model"] = {"inertia": 2.0}
    assert plots.legend_labels([a, b]) == ["J = 1", "J = 2"]
    # Different laws: their types; nothing differing: the experiment names, then numbers.
    pid = {"controller": {"type": "pid", "gains": {"kp": 1.0}}}
    assert plots.legend_labels([pid, a]) == ["pid", "arsmc"]
    same = [{"experiment": {"name": "x"}}, {"experiment": {"name": "y"}}]
    assert plots.legend_labels(same) == ["x", "y"]
    assert plots.legend_labels([{}, {}]) == ["run 1", "run 2"]
    assert plots.legend_labels([a]) == ["arsmc_sine"]


def test_time_response_plots_exactly_the_recorded_arrays(full: tuple) -> None:
    runs, results = full
    result = results["time_response.png"]
    assert set(result.axes_data) == {"theta", "omega"}
    for label, table, _ in runs:
        for axis in ("theta", "omega"):
            line = result.axes_data[axis][f"{label}/{axis}"]
            np.testing.assert_array_equal(line.x, table["t"])
            np.testing.assert_array_equal(line.y, table[axis])
            np.testing.assert_array_equal(
                result.axes_data[axis][f"{label}/{axis}_ref"].y, table[f"{axis}_ref"]
            )
    assert result.axes_data["theta"]["k_i = 2/theta"].label == "k_i = 2: θ"
    assert_real_png(result.path)


def test_event_markers_on_every_time_axis(full: tuple) -> None:
    _, results = full
    expected = [(1.0, "load step"), (2.2, "swap to SMC")]  # both runs share them: drawn once
    assert results["time_response.png"].vlines == {"theta": expected, "omega": expected}
    assert results["control.png"].vlines == {"u": expected, "parts": expected}
    assert results["electrical.png"].vlines == {"current": expected, "voltage": expected}
    for name in ("error.png", "sliding_surface.png", "inertia_estimate.png"):
        assert list(results[name].vlines.values()) == [expected], name
    assert results["phase_portrait.png"].vlines == {}  # not a time plot


def test_absent_quantities_are_omitted(tmp_path: Path) -> None:
    table = {"t": T, "theta": np.full(N, np.nan), "omega": np.exp(-T)}
    result = plots.plot_time_response([("open loop", table, {})], tmp_path / "t.png")
    assert set(result.axes_data) == {"omega"}
    assert set(result.axes_data["omega"]) == {"open loop/omega"}
    assert result.vlines == {}
    with pytest.raises(plots.PlotError):
        plots.plot_sliding_surface([("open loop", table, {})], tmp_path / "s.png")


def test_control_draws_u_command_parts_and_limits(full: tuple, tmp_path: Path) -> None:
    runs, results = full
    result = results["control.png"]
    label, table, _ = runs[0]
    np.testing.assert_array_equal(result.axes_data["u"][f"{label}/voltage"].y, table["voltage"])
    np.testing.assert_array_equal(
        result.axes_data["u"][f"{label}/voltage_command"].y, table["voltage_command"]
    )
    for part in ("u_a", "u_s1", "u_s2"):
        np.testing.assert_array_equal(result.axes_data["parts"][f"{label}/{part}"].y, table[part])
    assert result.hlines["u"] == [(12.0, "±V_max"), (-12.0, "±V_max")]
    assert_real_png(result.path)

    # No saturation: no limit lines, and a command equal to u is not drawn twice.
    table = dict(table, voltage=table["voltage_command"])
    info = {"parameters": {"motor_sim": {"voltage_max": 12.0, "saturation_enabled": False}}}
    result = plots.plot_control([("a", table, info)], tmp_path / "c2.png")
    assert "u" not in result.hlines
    assert set(result.axes_data["u"]) == {"a/voltage"}


def test_error_phase_portrait_and_sliding_surface(full: tuple) -> None:
    runs, results = full
    label, table, _ = runs[1]
    error = results["error.png"]
    np.testing.assert_array_equal(error.axes_data["error"][f"{label}/error"].y, table["error"])
    assert_real_png(error.path)

    phase = results["phase_portrait.png"]
    line = phase.axes_data["phase"][f"{label}/phase"]
    np.testing.assert_array_equal(line.x, table["error"])
    np.testing.assert_array_equal(line.y, table["error_rate"])
    np.testing.assert_array_equal(phase.axes_data["phase"]["origin"].x, [0.0])
    np.testing.assert_array_equal(phase.axes_data["phase"]["origin"].y, [0.0])
    np.testing.assert_array_equal(phase.axes_data["phase"][f"{label}/start"].x, table["error"][:1])
    assert_real_png(phase.path)

    surface = results["sliding_surface.png"]
    np.testing.assert_array_equal(
        surface.axes_data["s"][f"{label}/sliding_surface"].y, table["sliding_surface"]
    )
    assert_real_png(surface.path)


def test_error_falls_back_to_reference_minus_output(tmp_path: Path) -> None:
    table = {
        "t": T,
        "theta": np.full(N, np.nan),
        "omega": 1.0 - np.exp(-T),
        "omega_ref": np.ones(N),
    }
    result = plots.plot_error([("speed", table, {})], tmp_path / "e.png")
    np.testing.assert_array_equal(
        result.axes_data["error"]["speed/error"].y, table["omega_ref"] - table["omega"]
    )


def test_inertia_estimate_with_true_value_and_bounds(full: tuple) -> None:
    runs, results = full
    result = results["inertia_estimate.png"]
    for label, table, _ in runs:
        np.testing.assert_array_equal(
            result.axes_data["J"][f"{label}/inertia_estimate"].y, table["inertia_estimate"]
        )
    assert sorted(result.hlines["J"]) == [
        (0.5, "J_min, J_max"),
        (1.0, "true J"),
        (1.5, "J_min, J_max"),
    ]
    assert_real_png(result.path)


def test_electrical_current_and_voltage_with_limits(full: tuple) -> None:
    runs, results = full
    result = results["electrical.png"]
    label, table, _ = runs[0]
    np.testing.assert_array_equal(
        result.axes_data["current"][f"{label}/current"].y, table["current"]
    )
    np.testing.assert_array_equal(
        result.axes_data["voltage"][f"{label}/voltage"].y, table["voltage"]
    )
    assert (12.0, "±V_max") in result.hlines["voltage"]
    assert_real_png(result.path)


def test_comparison_plots_both_and_their_difference(tmp_path: Path) -> None:
    y_a = np.sin(3.0 * T)
    y_b = y_a + 1e-6 * T
    result = plots.plot_comparison(
        T, y_a, y_b, ["bond graph", "ODE"], tmp_path / "cmp.png", ylabel="ω [rad/s]"
    )
    np.testing.assert_array_equal(result.axes_data["comparison"]["bond graph"].y, y_a)
    np.testing.assert_array_equal(result.axes_data["comparison"]["ODE"].y, y_b)
    np.testing.assert_array_equal(result.axes_data["difference"]["difference"].y, y_a - y_b)
    assert_real_png(result.path)
    with pytest.raises(ValueError, match="labels"):
        plots.plot_comparison(T, y_a, y_b, ["one"], tmp_path / "x.png")


def test_plot_all_writes_what_applies_and_skips_the_rest(full: tuple, tmp_path: Path) -> None:
    _, results = full
    assert list(results) == [
        "time_response.png",
        "control.png",
        "error.png",
        "phase_portrait.png",
        "sliding_surface.png",
        "inertia_estimate.png",
        "electrical.png",
    ]
    for result in results.values():
        assert_real_png(result.path)

    # A PID-like run: no sliding surface, no estimate, no current (all-NaN counts as absent).
    table, info = closed_loop_run(2.0, with_arsmc=False)
    del table["current"]
    table["inertia_estimate"] = np.full(N, np.nan)
    results = plots.plot_all([("pid", table, info)], tmp_path / "pid")
    assert [r.path.name for r in results] == [
        "time_response.png",
        "control.png",
        "error.png",
        "phase_portrait.png",
    ]
    assert sorted(p.name for p in (tmp_path / "pid").iterdir()) == sorted(
        r.path.name for r in results
    )


def _pixels(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The RGB pixels of one line drawn on a bare panel of plots' size and resolution."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=plots.PANEL_SIZE, dpi=plots.DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.08, 0.1, 0.9, 0.85))
    ax.plot(x, y, color="C0", linewidth=1.0)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(-14.0, 14.0)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def test_envelope_draws_the_same_picture_as_every_point() -> None:
    """A 10 kHz control signal (100k points) with single-sample spikes and a chattering part:
    its min-max envelope (~8k points) leaves all but a few antialiased edge pixels as the whole
    line draws them; keeping every 25th point instead loses spikes, which shows the check can
    tell. A pixel counts as changed when a channel moves by more than a quarter of its range."""
    t = np.arange(100_001) * 1e-4
    rng = np.random.default_rng(3)
    u = 6.0 * np.sin(t) + np.where(rng.random(t.size) < 0.5, 4.0, -4.0) * (t > 6.0)
    u[rng.choice(np.arange(1_000, 55_000), 30, replace=False)] = 12.0
    x, y = plots.envelope(t, u)
    assert len(x) <= 2 * plots.ENVELOPE_BUCKETS + 1
    whole = _pixels(t, u).astype(int)

    def changed(drawn: np.ndarray) -> float:
        return float((np.abs(drawn - whole).max(axis=-1) > 64).mean())

    kept, strided = changed(_pixels(x, y)), changed(_pixels(t[::25], u[::25]))
    assert kept < 0.001
    assert strided > 0.01 and strided > 20 * kept
    # Every bucket's extremes are kept; a NaN gap or a phase portrait is left whole.
    assert y.max() == u.max() and y.min() == u.min()
    gap = u.copy()
    gap[500] = np.nan
    assert len(plots.envelope(t, gap)[0]) == t.size
    assert len(plots.envelope(u, t)[0]) == t.size
