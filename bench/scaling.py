"""Section 6: cost against run length and control rate; fit time = a + b * steps, report R^2."""

from __future__ import annotations

from typing import Any

import numpy as np

from bench.common import EXPERIMENTS, Row, Section, fmt_time, interleaved
from bench.ros_common import ros_run
from servo_sim.experiment import load_experiment
from servo_sim.sim.batch import variant
from servo_sim.sim.loop import simulate


def fit(steps: list[int], times: list[float]) -> dict[str, float]:
    """Least-squares ``time = a + b * steps`` and its R^2."""
    x, y = np.asarray(steps, float), np.asarray(times, float)
    b, a = np.polyfit(x, y, 1)
    pred = a + b * x
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return {"a_s": float(a), "b_s_per_step": float(b), "r2": 1.0 - ss_res / ss_tot}


def _row(label: str, points: list[tuple[Any, int, float]], f: dict[str, float]) -> Row:
    pts = ", ".join(f"{p}: {fmt_time(t)}" for p, _, t in points)
    return Row(label, pts, "time = a + b·steps",
               f"a = {fmt_time(max(f['a_s'], 0.0)) if f['a_s'] >= 0 else '<0'}, "
               f"b = {f['b_s_per_step'] * 1e6:.1f} µs/step",
               f"R² = {f['r2']:.4f}")  # fmt: skip


def run(quick: bool) -> Section:
    sec = Section("scaling", "6. Scaling with run length and control rate")
    exp = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    repeats = 1 if quick else 3
    lengths = [0.05, 0.1, 0.2, 0.5] if quick else [1.0, 3.0, 10.0, 30.0, 100.0]
    points = []
    for d in lengths:
        e = variant(exp, plant={"duration": d})
        t = interleaved({"p": lambda e=e: simulate(e)}, repeats)["p"]["median"]
        points.append((f"{d:g} s", e.steps, t))
    f_len = fit([p[1] for p in points], [p[2] for p in points])
    sec.rows.append(_row("in-process, run length at 1 kHz", points, f_len))
    rates = [100, 1000, 10000] if quick else [100, 300, 1000, 3000, 10000]
    span = 0.05 if quick else 2.0
    points_r = []
    for hz in rates:
        e = variant(exp, plant={"duration": span, "period": 1.0 / hz})
        t = interleaved({"p": lambda e=e: simulate(e)}, repeats)["p"]["median"]
        points_r.append((f"{hz} Hz", e.steps, t))
    f_rate = fit([p[1] for p in points_r], [p[2] for p in points_r])
    sec.rows.append(_row(f"in-process, control rate, {span:g} s simulated", points_r, f_rate))
    ros_lengths = [0.2, 0.4] if quick else [1.0, 3.0, 10.0]
    points_ros, raw_ros = [], []
    for d in ros_lengths:
        res = ros_run(exp, "events", d)
        raw_ros.append(res)
        points_ros.append((f"{d:g} s", res["steps"], res["wall_time"]))
    f_ros = fit([p[1] for p in points_ros], [p[2] for p in points_ros])
    sec.rows.append(_row("ROS lockstep (whole run incl. start-up), 1 kHz", points_ros, f_ros))
    sec.raw = {
        "length": {"points": points, "fit": f_len},
        "rate": {"points": points_r, "fit": f_rate},
        "ros": {"points": points_ros, "fit": f_ros, "runs": raw_ros},
    }
    sec.notes.append(
        "In-process: median of the repeats; the intercept a is the plant build and set-up. "
        "ROS: wall time of run_experiment, so a is the start-up and shutdown of the 4 processes "
        "and b the inverse lockstep rate."
    )
    return sec
