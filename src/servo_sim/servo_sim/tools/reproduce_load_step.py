"""Disturbance rejection in ``servo-sim reproduce``: the load torque the paper counts in d(t).

Each experiment (``pid_speed_load_step.yaml``, ``arsmc_motor_load_step.yaml``) runs twice, with
its load step and with a step of 0 N m: the deviation the load causes is the difference of the
two runs step by step (exactly 0 before the step, free of the loop's own tracking error). This
module measures it (:mod:`servo_sim.analysis.recovery`), sets it beside what the plant's
parameters predict, draws ``load_step_rejection.png`` and writes its REPORT.md section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from servo_sim.analysis.recovery import recovery

#: Scenario -> (experiment file, overrides), as in reproduce.SCENARIOS.
SCENARIOS: dict[str, tuple[str, dict[str, Any]]] = {
    "pid_speed_load_step": ("pid_speed_load_step.yaml", {}),
    "arsmc_motor_load_step": ("arsmc_motor_load_step.yaml", {}),
}
#: In-process, as the other 10 kHz scenarios: the ARSMC runs are 160k lockstep steps each, the
#: PID runs 6k (about 45 s each through ROS on two busy cores). tests/test_torque_rating.py runs
#: a load step through ROS and checks it gives the same run.json numbers.
IN_PROCESS = frozenset(SCENARIOS)
#: ``--quick``: the step (at 7.85 s) and a little of its aftermath.
QUICK_DURATION = {"arsmc_motor_load_step": 10.0}
FIGURE = "load_step_rejection.png"
#: Recovered speed: within 2 % of the loops' 1 rad/s (the PID's set-point, the amplitude of
#: the ARSMC's theta_d' = cos t), the band of Fig 10's settling time.
SPEED_BAND = 0.02  # rad/s
#: Windows before the step and at the end of a run: a tenth of a second for the speed loop,
#: one period of theta_d = sin t for the ARSMC (its tracking error repeats with it).
WINDOW = {"pid_speed_load_step": 0.1, "arsmc_motor_load_step": 2.0 * math.pi}


def load_step(info: Mapping[str, Any]) -> tuple[float, float]:
    """``(t, amount)`` of the run's load-torque step event (s, N m at the output shaft)."""
    for event in info.get("events") or []:
        value = event.get("value") or {}
        if event.get("kind") == "load_torque" and value.get("type") == "step":
            return float(event["t"]), float(value["amount"])
    raise ValueError(f"run {info.get('experiment', {}).get('name')!r} has no load-torque step")


def pair(runs: list) -> tuple[Any, Any]:
    """The (unloaded, loaded) runs of a scenario: the step of 0 N m and the other one."""
    by_load = sorted(runs, key=lambda r: abs(load_step(r.info)[1]))
    if len(by_load) != 2 or load_step(by_load[0].info)[1] != 0.0:
        raise ValueError("a load-step scenario runs once with a 0 N m step and once with a load")
    return by_load[0], by_load[1]


def _volts_per_load(values: Mapping[str, float]) -> float:
    """V of terminal voltage that holds 1 N m of load at the output shaft: R/(eta n k)."""
    return values["armature_resistance"] / (
        values["gear_efficiency"] * values["gear_ratio"] * values["torque_constant"]
    )


def drive_torque(table: Mapping[str, np.ndarray], values: Mapping[str, float]) -> np.ndarray:
    """The drive torque at the output shaft, eta n k i (N m), from the recorded current."""
    return (
        values["gear_efficiency"]
        * values["gear_ratio"]
        * values["torque_constant"]
        * np.asarray(table["current"])
    )


def _window(name: str, t: np.ndarray, step_time: float) -> float:
    """The scenario's window, or half the time after the step when that is shorter (quick)."""
    return min(WINDOW[name], 0.5 * (float(t[-1]) - step_time))


def _final_mean(t: np.ndarray, e: np.ndarray, window: float) -> float:
    keep = t >= t[-1] - window
    return float(np.mean(e[keep]))


def rows(name: str, runs: list) -> list[dict[str, Any]]:
    """The recovery of one scenario's loaded run against its unloaded twin, one row per
    deviation: peak, recovery into the band, final value beside its prediction from the
    plant's parameters and the law's gains, and the loaded run's own error at the end."""
    free, loaded = pair(runs)
    step_time, amount = load_step(loaded.info)
    a, b = free.table, loaded.table
    t = b["t"]
    if not np.array_equal(a["t"], t):
        raise ValueError(f"{name}: the loaded and unloaded runs have different steps")
    window = _window(name, t, step_time)
    values = loaded.info["model_values"]
    gains = loaded.info["controller"]["gains"]
    d_volts = amount * _volts_per_load(values)  # the load as a voltage (section 4.4)
    speed = recovery(t, b["omega"] - a["omega"], step_time, SPEED_BAND, window)
    if name == "pid_speed_load_step":
        # Integral action: the integrator takes Delta u = R T_L/(eta n k) from the angle lost.
        angle_predicted = -d_volts / (float(gains["ki"]) * values["tach_constant"])
        angle_band, angle_rule = None, "-"
        own = _final_mean(t, b["omega_ref"] - b["omega"], window)
        own_text = f"ω_d - ω: {own:.3g} rad/s"
    else:
        # Inside the boundary layer u = J_hat w - (k_s + k/phi) s: no integral action, a
        # constant load leaves s = -d/g, e = s/c.
        g = float(gains["k_s"]) + float(gains["k"]) / float(gains["boundary_width"])
        angle_predicted = -d_volts / (float(gains["c"]) * g)
        free_error = np.abs(a["theta"] - a["theta_ref"])[t >= t[-1] - window]
        angle_band = float(free_error.max())
        angle_rule = "max abs(θ - θ_d) of the unloaded run, last window"
        own = _final_mean(t, b["theta"] - b["theta_ref"], window)
        own_text = f"θ - θ_d: {own * 1e3:.3g} mrad"
    deviation = b["theta"] - a["theta"]
    angle = recovery(t, deviation, step_time, angle_band or 1.0, window)
    out = [
        {
            "run": name,
            "deviation": "ω - ω_unloaded [rad/s]",
            "peak": speed.peak,
            "peak at [s after step]": speed.peak_time,
            "band": f"{SPEED_BAND:g} rad/s (2 % of 1 rad/s)",
            "recovered after [s]": speed.recovery_time,
            "final (mean, last window)": speed.final_mean,
            "predicted final": 0.0,
            "loaded run's own error at the end (mean)": own_text,
        },
        {
            "run": name,
            "deviation": "θ - θ_unloaded [rad]",
            "peak": angle.peak,
            "peak at [s after step]": angle.peak_time,
            "band": "-" if angle_band is None else f"{angle_band:.3g} rad ({angle_rule})",
            "recovered after [s]": "-" if angle_band is None else angle.recovery_time,
            "final (mean, last window)": angle.final_mean,
            "predicted final": angle_predicted,
            "loaded run's own error at the end (mean)": own_text,
        },
    ]
    return out


def _line(result, ax, axis: str, key: str, x, y, label: str, **style) -> None:
    from servo_sim.analysis.plots import Line, envelope

    x, y = np.asarray(x), np.asarray(y)
    ax.plot(*envelope(x, y), label=label, **style)
    result.axes_data.setdefault(axis, {})[key] = Line(x, y, label)


def _hline(result, ax, axis: str, y: float, label: str, legend: bool = True, **style) -> None:
    ax.axhline(y, label=label if legend else None, **style)
    result.hlines.setdefault(axis, []).append((y, label))


def _column(result, axes, name: str, runs: list, colours: tuple[str, str]) -> None:
    """One scenario's three panels: response, deviation, drive torque."""
    from servo_sim.analysis.plots import EVENT_STYLE, LIMIT_STYLE

    top, middle, bottom = axes
    free, loaded = pair(runs)
    step_time, amount = load_step(loaded.info)
    t = loaded.table["t"]
    pid = name == "pid_speed_load_step"
    keys = {k: f"{name}/{k}" for k in ("response", "deviation", "torque")}
    for run, c, what in ((free, colours[0], "no load"), (loaded, colours[1], f"{amount:g} N m")):
        tab, label = run.table, f"{name}, {what}"
        if pid:
            _line(result, top, keys["response"], f"{label}/omega", tab["t"], tab["omega"], label,
                  color=c)  # fmt: skip
        else:
            error = tab["theta"] - tab["theta_ref"]
            _line(result, top, keys["response"], f"{label}/error", tab["t"], error, label,
                  color=c, lw=0.8)  # fmt: skip
        torque = drive_torque(tab, run.info["model_values"])
        _line(result, bottom, keys["torque"], f"{label}/drive_torque", tab["t"], torque,
              f"{label}: drive torque η n k i", color=c, lw=0.8)  # fmt: skip
    row = {r["deviation"]: r for r in rows(name, runs)}
    if pid:
        _line(result, top, keys["response"], "omega_ref", t, loaded.table["omega_ref"], "ω_d",
              color="k", ls="--", lw=0.8)  # fmt: skip
        top.set_ylabel("ω [rad/s]")
        top.set_title("PID speed loop (Fig 10 gains, k_i = 200), 10 kHz")
        deviation = loaded.table["omega"] - free.table["omega"]
        middle.set_ylabel("ω - ω_no load [rad/s]")
        band = SPEED_BAND
    else:
        top.set_ylabel("θ - θ_d [rad]")
        top.set_title("ARSMC on the motor (Figs 17/18), 10 kHz, sat(s/φ)")
        deviation = loaded.table["theta"] - free.table["theta"]
        middle.set_ylabel("θ - θ_no load [rad]")
        angle = row["θ - θ_unloaded [rad]"]
        band = float(angle["band"].split()[0])
        predicted = angle["predicted final"]
        _hline(result, middle, keys["deviation"], predicted,
               f"predicted offset -d/(c g) = {predicted * 1e3:.3g} mrad", color="k", ls=":",
               lw=1.0)  # fmt: skip
        # the start-up transient (theta(0) = 0.2 rad) would hide the load's effect
        shown = np.abs(error)[t >= step_time - WINDOW[name]]
        top.set_ylim(-1.5 * shown.max(), 1.5 * shown.max())
    _line(result, middle, keys["deviation"], "deviation", t, deviation,
          f"deviation the load causes ({amount:g} N m)", color=colours[1])  # fmt: skip
    for y in (-band, band):
        _hline(result, middle, keys["deviation"], y, f"band ±{band:.3g}", y > 0, color="0.4",
               ls="--", lw=0.8)  # fmt: skip
    rating = (loaded.info.get("torque_rating") or {}).get("limit_Nm")
    for y in (-rating, rating) if rating else ():
        _hline(result, bottom, keys["torque"], y, f"gear rating ±{rating:g} N m (Table 2)", y > 0,
               **LIMIT_STYLE)  # fmt: skip
    if "load_torque" in loaded.table:
        _line(result, bottom, keys["torque"], "load_torque", t, loaded.table["load_torque"],
              "load torque T_L", color="k", ls="--", lw=0.8)  # fmt: skip
    bottom.set_ylabel("torque at the output shaft [N m]")
    for ax, key in zip(axes, keys.values(), strict=True):
        ax.axvline(step_time, **EVENT_STYLE)
        result.vlines.setdefault(key, []).append((step_time, "load step"))
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right" if ax is bottom else "best")


def plot(runs: Mapping[str, list], path: Path):
    """``load_step_rejection.png``: per scenario (a column), the response of both runs, the
    deviation the load causes with its band (and the ARSMC's predicted offset), and the drive
    torque against the gear's continuous rating; one colour per run. Returns a
    ``plots.PlotResult`` (axes ``"<scenario>/response"``, ``"/deviation"``, ``"/torque"``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from servo_sim.analysis.plots import DPI, PlotResult

    fig = Figure(figsize=(14.0, 10.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(3, len(SCENARIOS), squeeze=False)
    result = PlotResult(path=Path(path))
    for col, name in enumerate(SCENARIOS):
        colours = (f"C{2 * col}", f"C{2 * col + 1}")
        _column(result, grid[:, col], name, runs[name], colours)
    fig.suptitle("Load-torque step at the output shaft: rejection by the PID and the ARSMC")
    fig.savefig(path)
    return result


def _cell(value: Any) -> str:
    if value is None:
        return "never (outside at the end)"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|")


def report_section(runs: Mapping[str, list]) -> list[str]:
    """REPORT.md's load-step section: the figure, the recovery table and the torque rating."""
    table = [row for name in SCENARIOS for row in rows(name, runs[name])]
    keys = list(table[0])
    lines = [
        "",
        "## Disturbance rejection: a load-torque step at the output shaft",
        "",
        f"![{FIGURE}]({FIGURE})",
        "",
        "The paper counts the load torque T_L in the disturbance d(t) of its sliding-mode "
        "design and never applies one. Here a 0.9 N m step (half of Table 2's 1.8 N m "
        "continuous rating at the gear output, reasons in the experiment files) hits the Fig 10 "
        "PID speed loop at 0.3 s and the Figs 17/18 ARSMC at 7.85 s. Each experiment also runs "
        "with a 0 N m step; the deviation is the loaded run minus that one, step by step "
        "(exactly 0 before the step). 'Recovered after' is the time from the step on which the "
        "deviation stays inside the band to the end; 'final' its mean over the last window "
        "(0.1 s; one period of θ_d for the ARSMC). The predictions come from the plant's "
        "parameters and the gains: the PID's integrator takes the extra voltage "
        "R T_L/(η n k) from the angle lost, -R T_L/(η n k k_i k_tach); the ARSMC has no "
        "integral action, and inside its boundary layer a constant load leaves "
        "e = -R T_L/(η n k c (k_s + k/φ)).",
        "",
        "| " + " | ".join(k.replace("|", "\\|") for k in keys) + " |",
        "|" + " --- |" * len(keys),
    ]
    for row in table:
        lines.append("| " + " | ".join(_cell(row[k]) for k in keys) + " |")
    lines += ["", "Drive torque against the gear's continuous rating (`run.json` `torque_rating`):"]
    lines.append("")
    for name in SCENARIOS:
        for run in pair(runs[name]):
            rating = run.info.get("torque_rating")
            if rating:
                lines.append(
                    f"* {run.name}: max abs(η n k i) = {rating['max_abs_Nm']:.3g} N m, "
                    f"{rating['time_over_s']:.3g} s beyond {rating['limit_Nm']:g} N m"
                )
    return lines
